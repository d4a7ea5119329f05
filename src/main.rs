//! The `kappa` binary: a thin shell around `kappa-cli`.

// Large arrays on transparent huge pages (fewer TLB misses at N = 1e6; the same bits).
#[global_allocator]
static ALLOC: kappa_sim::alloc::HugePages = kappa_sim::alloc::HugePages;

fn main() -> std::process::ExitCode {
    kappa_cli::main()
}
