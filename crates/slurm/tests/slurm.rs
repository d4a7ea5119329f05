//! Slurm scripts from hostile input. The sweep name and the results path used to go into the
//! generated scripts unquoted (comment, `--job-name`, `--output`, `--chdir`): a newline and
//! `touch` in the name ran as a command when the script ran, and ended the `#SBATCH` block,
//! so that `--array` and `--signal` were silently dropped.

use std::path::{Path, PathBuf};

use kappa_slurm::{ArrayKind, SlurmError, SubmitOptions, submit};
use kappa_sweep::validate::LoadedSweep;

/// The arguments of one `#SBATCH` line as sbatch reads them (src/sbatch/opt.c,
/// `_get_argument`: a backslash escapes the next character, quotes group whitespace, an
/// unquoted `#` starts a comment).
fn sbatch_parse(line: &str) -> Vec<String> {
    let mut args = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        while chars.next_if(|c| c.is_whitespace()).is_some() {}
        let Some(&first) = chars.peek() else { break };
        if first == '#' {
            break;
        }
        let (mut arg, mut quote) = (String::new(), None);
        while let Some(c) = chars.next() {
            match (c, quote) {
                ('\\', _) => arg.extend(chars.next()),
                (q, None) if q == '"' || q == '\'' => quote = Some(q),
                (q, Some(open)) if q == open => quote = None,
                ('#', None) => {
                    args.extend((!arg.is_empty()).then_some(arg));
                    return args;
                }
                (c, None) if c.is_whitespace() => break,
                (c, _) => arg.push(c),
            }
        }
        args.push(arg);
    }
    args
}

fn smoke(name: &str) -> LoadedSweep {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../workflows/smoke.toml")).unwrap();
    let mut loaded = kappa_sweep::validate::parse(Path::new("smoke.toml"), &text).unwrap();
    // Past the name check: the scripts must hold whatever the name is.
    loaded.file.name = Some(name.to_owned());
    loaded
}

fn options(results: &Path, kappa: &Path) -> SubmitOptions {
    SubmitOptions {
        results: results.to_owned(),
        partition: Some("debug".into()),
        time: Some("01:00:00".into()),
        cpus_per_task: 2,
        max_running: Some(3),
        signal_before_s: 120,
        sbatch_args: vec!["--account=a b".into()],
        kappa: kappa.to_owned(),
        dry_run: true,
    }
}

#[test]
fn hostile_names_and_paths_reach_sbatch_and_the_shell_as_plain_text() {
    let scratch = tempfile::tempdir().unwrap();
    let hostile = "we ird 'q\" $(touch pwned1) `touch pwned2`; touch pwned3 #x %A";
    let base = scratch.path().join(hostile);
    std::fs::create_dir_all(&base).unwrap();
    let results = base.join("results");
    // The "kappa" of the scripts records its arguments, one per line.
    let argv = scratch.path().join("argv.txt");
    let kappa = base.join("fake kappa");
    std::fs::write(
        &kappa,
        format!("#!/bin/sh\nfor a in \"$@\"; do printf '%s\\n' \"$a\" >> '{}'; done\n", argv.display()),
    )
    .unwrap();
    std::fs::set_permissions(&kappa, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let report = submit(&smoke("smoke\ntouch pwned4"), &options(&results, &kappa)).unwrap();
    assert_eq!(report.scripts.len(), 4, "packings, two task arrays, summary");
    let dir = results.join("slurm/submissions/0001");
    let manifest = dir.join("manifest.json");
    for ((a, _), (_, text, _)) in report.arrays.iter().zip(&report.scripts) {
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[1].starts_with("# kappa sweep "), "one comment line: {text}");
        // The directives are one block right after the comment, one argument each.
        let directives: Vec<Vec<String>> = lines[2..]
            .iter()
            .take_while(|l| l.starts_with("#SBATCH "))
            .map(|l| sbatch_parse(&l["#SBATCH ".len()..]))
            .collect();
        assert!(directives.iter().all(|d| d.len() == 1), "{directives:?}");
        assert!(
            !lines[2 + directives.len()..].iter().any(|l| l.starts_with("#SBATCH")),
            "no directive after the block: {text}"
        );
        let args: Vec<&str> = directives.iter().map(|d| d[0].as_str()).collect();
        let logs = dir.join("logs").display().to_string().replace('%', "%%");
        let output = match a.kind {
            ArrayKind::Summary => format!("--output={logs}/summary-%j.out"),
            _ => format!("--output={logs}/{}-%A_%a.out", a.name),
        };
        for want in [
            output,
            format!("--chdir={}", results.display()),
            "--signal=B:TERM@120".into(),
            "--account=a b".into(),
            format!("--job-name=kappa-smoke\\ntouch pwned4-{}", a.name),
        ] {
            assert!(args.contains(&want.as_str()), "{want} not in {args:?}");
        }
        if a.kind != ArrayKind::Summary {
            assert!(args.iter().any(|x| x.starts_with("--array=")), "{args:?}");
        }
        // The shell runs the body with every argument intact, and nothing else.
        let _ = std::fs::remove_file(&argv);
        let out = std::process::Command::new("bash")
            .arg("-c")
            .arg(text)
            .current_dir(scratch.path())
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let mut want: Vec<String> = ["slurm", "worker", "--manifest"].map(String::from).into();
        want.push(manifest.display().to_string());
        want.push("--array".into());
        if a.kind == ArrayKind::Summary {
            want.extend(["summary".to_owned(), "report".to_owned(), results.display().to_string()]);
        } else {
            want.push(a.name.clone());
        }
        assert_eq!(std::fs::read_to_string(&argv).unwrap().lines().collect::<Vec<_>>(), want);
    }
    for n in 1..=4 {
        assert!(!scratch.path().join(format!("pwned{n}")).exists(), "pwned{n} was created");
    }
}

#[test]
fn a_control_character_in_a_path_or_an_option_is_refused() {
    let scratch = tempfile::tempdir().unwrap();
    let bad_results = scratch.path().join("r\ntouch x");
    let e = submit(&smoke("smoke"), &options(&bad_results, Path::new("/usr/bin/kappa"))).unwrap_err();
    assert!(
        matches!(
            e,
            SlurmError::Unscriptable {
                what: "the results directory",
                ..
            }
        ),
        "{e}"
    );
    let mut opts = options(&scratch.path().join("r"), &PathBuf::from("/usr/bin/kappa"));
    opts.sbatch_args.push("--account=x\n#SBATCH --wrap=id".into());
    let e = submit(&smoke("smoke"), &opts).unwrap_err();
    assert!(matches!(e, SlurmError::Unscriptable { what: "--sbatch-arg", .. }), "{e}");
}
