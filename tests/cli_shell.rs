//! The command line about itself: `kappa --version` names the commit the binary was built from,
//! `kappa completions SHELL` and `kappa man` are generated from the commands it has.

use std::path::Path;
use std::process::Command;

fn kappa(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kappa")).args(args).output().expect("run kappa");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (code, stdout, stderr) = kappa(args);
    assert_eq!(code, 0, "`kappa {}` exited {code}:\n{stderr}", args.join(" "));
    stdout
}

/// `kappa --version` printed the package version alone, so two binaries of different code
/// could not be told apart; it now carries the commit that provenance records.
#[test]
fn version_names_the_commit_the_binary_was_built_from() {
    let head = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")))
        .output()
        .unwrap();
    let head = String::from_utf8_lossy(&head.stdout).trim().to_owned();
    assert_eq!(head.len(), 40, "the tests run in a git checkout");
    let want = format!("kappa {} (commit {head})", env!("CARGO_PKG_VERSION"));
    assert_eq!(ok(&["--version"]).trim(), want);
    assert_eq!(ok(&["version"]).trim(), want);
}

#[test]
fn bash_completions_offer_the_subcommands_and_their_flags() {
    let script = ok(&["completions", "bash"]);
    assert!(script.contains("complete -F _kappa"), "not a bash completion script:\n{script}");
    for word in ["status", "explain", "completions", "--retry-failed"] {
        assert!(script.contains(word), "the bash completions lack `{word}`");
    }
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        assert!(ok(&["completions", shell]).contains("status"), "{shell}");
    }
    let (code, _, stderr) = kappa(&["completions", "tcsh"]);
    assert_eq!(code, 2, "an unknown shell is a usage error: {stderr}");
    assert!(stderr.contains("bash"), "the error lists the shells: {stderr}");
}

/// The page is roff that `man` renders: a title header, named sections, the commands.
#[test]
fn man_page_is_roff_naming_kappa_and_its_commands() {
    let page = ok(&["man"]);
    let first = page.lines().find(|l| !l.starts_with(".ie") && !l.starts_with(".el")).unwrap_or("");
    assert!(page.lines().any(|l| l.starts_with(".TH kappa 1")), "no `.TH kappa 1` title line:\n{page}");
    assert!(first.starts_with('.') || first.starts_with("'\\\""), "roff starts with a request: {first}");
    for section in [".SH NAME", ".SH SYNOPSIS", ".SH DESCRIPTION", ".SH SUBCOMMANDS"] {
        assert!(page.contains(section), "no `{section}`");
    }
    assert!(page.contains("kappa\\-run") || page.contains("kappa-run"), "the commands are listed");
    assert!(page.contains(env!("CARGO_PKG_VERSION")), "the page names the version");
    // Where `man` exists, it must render the page without complaint.
    if let Ok(out) = Command::new("sh")
        .arg("-c")
        .arg("command -v groff >/dev/null && printf '%s' \"$PAGE\" | groff -man -Tutf8 -ww -z 2>&1")
        .env("PAGE", &page)
        .output()
    {
        let warnings = String::from_utf8_lossy(&out.stdout);
        assert!(warnings.trim().is_empty(), "groff warns about the page:\n{warnings}");
    }
    let dir = tempfile::tempdir().unwrap();
    ok(&["man", "--out", dir.path().to_str().unwrap()]);
    for name in ["kappa.1", "kappa-run.1", "kappa-status.1"] {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(text.contains(".TH kappa"), "{name} is not a man page");
    }
}
