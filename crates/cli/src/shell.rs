//! `kappa completions SHELL` and `kappa man`: generated from the clap definitions of the
//! command line itself, so they list exactly the commands and flags this binary has.

use std::path::PathBuf;

use crate::exit::{Fail, Failure};
use crate::output;

/// Print a shell completion script (bash, zsh, fish, elvish, powershell).
///
/// Install, e.g.: `kappa completions bash > ~/.local/share/bash-completion/completions/kappa`,
/// `kappa completions zsh > ~/.zfunc/_kappa`, `kappa completions fish >
/// ~/.config/fish/completions/kappa.fish`.
#[derive(clap::Args, Debug)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Print the man page kappa(1) in roff, or write one page per command into a directory.
///
/// Read it with `kappa man | man -l -`; `kappa man --out DIR` writes kappa.1 and
/// kappa-<command>.1 for every command (for `MANPATH`).
#[derive(clap::Args, Debug)]
pub struct ManArgs {
    /// Directory to write the pages into (created if missing) instead of printing kappa.1.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `kappa completions` of the command line `cmd` (given by the caller, so that this file does
/// not import the one that dispatches to it).
pub fn completions(args: &CompletionsArgs, mut cmd: clap::Command) -> anyhow::Result<()> {
    let mut text = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, "kappa", &mut text);
    output::print(&String::from_utf8_lossy(&text))
}

/// `kappa man` of the command line `cmd`.
pub fn man(args: &ManArgs, cmd: clap::Command) -> anyhow::Result<()> {
    match &args.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).fail(Failure::Output, format!("cannot create {}", dir.display()))?;
            clap_mangen::generate_to(cmd, dir).fail(Failure::Output, format!("cannot write the man pages into {}", dir.display()))?;
            output::print_line(&format!("wrote the man pages into {}", dir.display()))
        }
        None => {
            let mut page = Vec::new();
            clap_mangen::Man::new(cmd)
                .render(&mut page)
                .fail(Failure::Output, "cannot render the man page")?;
            output::print(&String::from_utf8_lossy(&page))
        }
    }
}
