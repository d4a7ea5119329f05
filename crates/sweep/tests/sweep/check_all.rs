//! Every problem of a sweep file in one pass: `kappa check` used to stop at the first key it
//! could not read (a bad value, an unknown key), so a file with three mistakes took three runs.

use std::path::Path;

use kappa_sweep::validate::parse;

use crate::BASE;

/// [`BASE`] with its bands given, for the tests that replace them.
fn good() -> String {
    BASE.replace("[sweep]", "[analysis]\nbands = 10\n\n[sweep]")
}

/// (line, column, key, a fragment of message or help) of each error, in file order.
fn problems(text: &str) -> Vec<(usize, usize, String, String)> {
    let errors = parse(Path::new("bad.toml"), text).err().unwrap_or_else(|| panic!("accepted:\n{text}"));
    errors
        .errors
        .iter()
        .map(|e| {
            assert!(e.to_string().starts_with("bad.toml:"), "names the file: {e}");
            (e.line, e.column, e.key.clone(), format!("{} {}", e.message, e.help.clone().unwrap_or_default()))
        })
        .collect()
}

#[test]
fn a_bad_value_an_unknown_key_and_a_nan_are_all_reported_at_once() {
    let text = good()
        .replace("phi = 0.88", "phi = nan")
        .replace("train_cycles = 3", "train_cycle = 3")
        .replace("bands = 10", "bands = \"ten\"");
    let found = problems(&text);
    let keys: Vec<&str> = found.iter().map(|p| p.2.as_str()).collect();
    assert_eq!(keys, ["system.phi", "protocol.train_cycle", "analysis.bands"], "{found:?}");
    let want = [
        (7, 7, "a packing fraction in (0.80"),
        (11, 1, "did you mean `train_cycles`?"),
        (14, 9, "expected a non-negative integer"),
    ];
    for ((line, column, fragment), got) in want.iter().zip(&found) {
        assert_eq!((got.0, got.1), (*line, *column), "{got:?}");
        assert!(got.3.contains(fragment), "`{fragment}` not in {got:?}");
    }
}

/// Blanking a bad key must not shift the others: the errors after it keep their lines, also
/// when the bad key is a whole unknown table whose keys would otherwise join the table above.
#[test]
fn an_unknown_table_is_set_aside_whole_and_the_rest_still_checked() {
    let text = good().replace("[protocol]", "[sytem]\nn = 3\n\n[protocol]").replace("seeds = 3", "seeds = 0");
    let found = problems(&text);
    let keys: Vec<&str> = found.iter().map(|p| p.2.as_str()).collect();
    assert_eq!(keys, ["sytem", "sweep.seeds"], "{found:?}");
    assert_eq!((found[0].0, found[1].0), (9, 21), "{found:?}");
    assert!(found[0].3.contains("did you mean `system`?"), "{found:?}");
}

/// A required key with a bad value is reported once, not again as missing.
#[test]
fn a_bad_required_key_is_not_reported_again_as_missing() {
    let text = good().replace("omega = [1.9, 4.44]", "omega = \"fast\"").replace("n = 500", "nn = 500");
    let found = problems(&text);
    let keys: Vec<&str> = found.iter().map(|p| p.2.as_str()).collect();
    assert_eq!(keys, ["system.nn", "sweep.omega"], "{found:?}");
    assert!(found.iter().all(|p| !p.3.contains("missing")), "{found:?}");
}

#[test]
fn a_good_file_still_parses() {
    let loaded = parse(Path::new("good.toml"), &good()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.file.system.n, 500);
}
