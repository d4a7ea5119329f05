//! The report's first screen: the answer to the paper's question, computed from the run.
//!
//! The verdict is read off the refits with ensemble errors ([`crate::wavenumber`]): every model
//! depends on `kappa` only through `kappa^2 = q^2 - omega^2`, which the free-wavenumber fit gives
//! with its sign, so whether the profiles are screened is whether `kappa^2` differs from 0 by
//! more than its error. That error is the standard error of the mean over a point's
//! configurations (the disorder the theory averages over), never the per-period errors of one
//! configuration. The table sets the run beside the paper's three fits.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::store::StoreContents;
use crate::tables::{Table, fixed, join_labels, pm};
use crate::theory::PAPER;
use crate::wavenumber::PointWavenumber;

/// `|kappa^2| / sigma` from which `kappa^2` is called different from 0.
pub const SIGNIFICANT: f64 = 3.0;

/// A measured frequency stands for a paper's one within this relative distance.
const PAPER_MATCH: f64 = 0.05;

/// The model the verdict and the paper table speak of: the sweep's first (its headline), the
/// exact model when no task names one.
pub fn headline_model(store: &StoreContents) -> String {
    store
        .tasks
        .iter()
        .find_map(|t| t.task.models.first())
        .map(|m| m.name().to_owned())
        .unwrap_or_else(|| "exact".into())
}

/// How `kappa^2` of one point compares with 0.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    /// Within [`SIGNIFICANT`] standard errors of 0.
    Zero,
    /// Above.
    Positive,
    /// Below.
    Negative,
    /// Fewer than two converged fits: no ensemble error.
    Unjudged,
}

/// One point's `kappa^2` against its error.
#[derive(Debug, Clone, Copy)]
struct Judged {
    omega: f64,
    kappa2: f64,
    /// `kappa^2 / sigma`, NaN when unjudged.
    z: f64,
    q_over_omega: f64,
    configs: usize,
    class: Class,
}

fn judge(p: &PointWavenumber) -> Judged {
    let k = p.kappa2;
    let sem = k.std / (k.count as f64).sqrt();
    let z = if k.count >= 2 && sem.is_finite() && sem > 0.0 {
        k.mean / sem
    } else {
        f64::NAN
    };
    let class = if !z.is_finite() {
        Class::Unjudged
    } else if z >= SIGNIFICANT {
        Class::Positive
    } else if z <= -SIGNIFICANT {
        Class::Negative
    } else {
        Class::Zero
    };
    Judged {
        omega: p.omega,
        kappa2: k.mean,
        z,
        q_over_omega: p.q_over_omega.mean,
        configs: k.count,
        class,
    }
}

/// `1.90, 2.50 and 3.20`.
fn omegas(list: &[&Judged]) -> String {
    join_labels(&list.iter().map(|j| format!("{:.2}", j.omega)).collect::<Vec<_>>())
}

/// The extreme of `key` over `list` (largest when `max`), with its point.
fn extreme<'a>(list: &[&'a Judged], key: fn(&Judged) -> f64, max: bool) -> Option<&'a Judged> {
    let cmp = |a: &&&Judged, b: &&&Judged| key(a).total_cmp(&key(b));
    if max {
        list.iter().max_by(cmp).copied()
    } else {
        list.iter().min_by(cmp).copied()
    }
}

/// `8 configurations` or `3 to 10 configurations`.
fn configs_text(list: &[Judged]) -> String {
    let lo = list.iter().map(|j| j.configs).min().unwrap_or(0);
    let hi = list.iter().map(|j| j.configs).max().unwrap_or(0);
    let range = if lo == hi { lo.to_string() } else { format!("{lo} to {hi}") };
    format!("{range} configuration{}", if hi == 1 { "" } else { "s" })
}

/// The paper's `kappa / omega` and `q / omega` ranges, from its fits.
fn paper_sentence() -> String {
    let ratio: Vec<f64> = PAPER.iter().map(|(w, k, _)| k / w).collect();
    let q: Vec<f64> = PAPER.iter().map(|(w, k, _)| (k * k + w * w).sqrt() / w).collect();
    let range = |v: &[f64]| {
        let (lo, hi) = (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        format!("{lo:.2}–{hi:.2}")
    };
    let at: Vec<String> = PAPER.iter().map(|(w, _, _)| format!("{w:.2}")).collect();
    format!(
        "The paper reports κ ≈ ω (κ/ω = {} at ω = {}, i.e. q/ω = {}).",
        range(&ratio),
        at.join(", "),
        range(&q)
    )
}

/// The one-paragraph verdict for the plain omega series of `model` (points without further
/// axes), from the refits with ensemble errors: whether `kappa^2` is compatible with 0 at each
/// frequency, what `q / omega` is, what that makes of the profiles, and the paper's claim
/// beside it. Every number is computed from `points`.
pub fn verdict(points: &[PointWavenumber], model: &str) -> String {
    let mine: Vec<&PointWavenumber> = points.iter().filter(|p| p.model == model).collect();
    // One series per set of further-axis values, the plain omega series first.
    let mut series: Vec<&BTreeMap<String, f64>> = Vec::new();
    for p in &mine {
        if !series.contains(&&p.axes) {
            series.push(&p.axes);
        }
    }
    series.sort_by_key(|a| !a.is_empty());
    let all: Vec<Judged> = mine.iter().map(|p| judge(p)).collect();
    if all.is_empty() {
        return format!("No frequency has a {model}-model fit yet: no verdict. {}", paper_sentence());
    }
    let mut out = format!(
        "From each configuration's profile refitted with a free wavenumber ({model} model, {} per ω; σ is the standard error of the mean over configurations, and |κ²|/σ ≥ {SIGNIFICANT} counts as significant)",
        configs_text(&all)
    );
    match series.as_slice() {
        [axes] if axes.is_empty() => {
            let _ = write!(out, ", {}", series_verdict(&all));
        }
        _ => {
            out.push_str(": ");
            for (i, axes) in series.iter().enumerate() {
                let judged: Vec<Judged> = mine.iter().filter(|p| &&p.axes == axes).map(|p| judge(p)).collect();
                let label = if axes.is_empty() {
                    "without further axes".to_owned()
                } else {
                    axes.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
                };
                // The first clause follows the colon; the others open sentences.
                let at = if i == 0 { "at" } else { "At" };
                let _ = write!(out, "{at} {label}, {} ", series_verdict(&judged));
            }
            out.pop();
        }
    }
    out.push(' ');
    out.push_str(&paper_sentence());
    out
}

/// The verdict on one series of points (`kappa^2 = ... is ...; q/omega = ...: what the profiles
/// are.`).
fn series_verdict(judged: &[Judged]) -> String {
    let of = |c: Class| judged.iter().filter(|j| j.class == c).collect::<Vec<_>>();
    let (zero, pos, neg, unjudged) = (of(Class::Zero), of(Class::Positive), of(Class::Negative), of(Class::Unjudged));
    let abs_z = |j: &Judged| j.z.abs();
    let z = |j: &Judged| j.z;
    let mut out = String::from("κ² = q² − ω² is ");
    let judged_count = judged.len() - unjudged.len();
    let mut parts = Vec::new();
    if judged_count > 0 && zero.len() == judged_count {
        let m = extreme(&zero, abs_z, true).expect("not empty");
        parts.push(format!(
            "compatible with 0 at every ω (largest |κ²|/σ = {:.1}, at ω = {:.2})",
            m.z.abs(),
            m.omega
        ));
    } else {
        if let Some(m) = extreme(&zero, abs_z, true) {
            parts.push(format!("compatible with 0 at ω = {} (|κ²|/σ ≤ {:.1})", omegas(&zero), m.z.abs()));
        }
        if let Some(m) = extreme(&pos, z, true) {
            parts.push(format!(
                "positive at ω = {} (up to κ²/σ = {:.1} at ω = {:.2}, where κ = √κ² = {:.2} = {:.2} ω)",
                omegas(&pos),
                m.z,
                m.omega,
                m.kappa2.sqrt(),
                m.kappa2.sqrt() / m.omega
            ));
        }
        if let Some(m) = extreme(&neg, z, false) {
            parts.push(format!("negative at ω = {} (down to κ²/σ = {:.1} at ω = {:.2})", omegas(&neg), m.z, m.omega));
        }
    }
    if !unjudged.is_empty() {
        parts.push(format!(
            "not judged at ω = {} (fewer than two converged fits: no spread to judge by)",
            omegas(&unjudged)
        ));
    }
    out.push_str(&match parts.as_slice() {
        [one] => one.clone(),
        [init @ .., last] => format!("{}, and {last}", init.join(", ")),
        [] => String::new(),
    });
    out.push_str(". ");
    let q: Vec<&Judged> = judged.iter().filter(|j| j.q_over_omega.is_finite()).collect();
    if let (Some(lo), Some(hi)) = (extreme(&q, |j| j.q_over_omega, false), extreme(&q, |j| j.q_over_omega, true)) {
        let v: Vec<f64> = q.iter().map(|j| j.q_over_omega).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let spread = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        } else {
            0.0
        };
        let _ = write!(
            out,
            "q/ω = {mean:.3} ± {spread:.3} (mean and spread over {} frequenc{}, from {:.3} at ω = {:.2} to {:.3} at ω = {:.2}): ",
            v.len(),
            if v.len() == 1 { "y" } else { "ies" },
            lo.q_over_omega,
            lo.omega,
            hi.q_over_omega,
            hi.omega
        );
    }
    let ratio = |j: &&Judged| j.kappa2.sqrt() / j.omega;
    // Where kappa^2 < 0 the wave is longer than the elastic one at the measured c_d.
    let longer = extreme(&neg, |j| j.q_over_omega, false).map(|m| {
        format!(
            "up to {:.0}% longer than the elastic one at the measured c_d where κ² < 0 (a medium stiffer than its c_d says)",
            100.0 * (1.0 / m.q_over_omega - 1.0)
        )
    });
    let conclusion = if judged_count == 0 {
        "with one configuration per frequency the run cannot tell screening from the scatter of the disorder".to_owned()
    } else if pos.is_empty() {
        match &longer {
            None => "the profiles are a damped elastic wave at the measured c_d, without screening".to_owned(),
            Some(l) => format!("the profiles are a damped wave without screening, {l}"),
        }
    } else if pos.len() == judged_count {
        let lo = pos.iter().map(ratio).fold(f64::INFINITY, f64::min);
        let hi = pos.iter().map(ratio).fold(f64::NEG_INFINITY, f64::max);
        format!("the profiles are screened at every frequency, with κ/ω = {lo:.2}–{hi:.2}")
    } else {
        let hi = pos.iter().map(ratio).fold(f64::NEG_INFINITY, f64::max);
        format!(
            "screening is significant only at ω = {} (κ/ω up to {hi:.2}); at the other frequencies the profiles are a damped {}",
            omegas(&pos),
            match &longer {
                None => "elastic wave".to_owned(),
                Some(l) => format!("wave without screening, {l}"),
            }
        )
    };
    out.push_str(&conclusion);
    out.push('.');
    out
}

/// The paper's three fits beside the run's nearest frequency (within 5%): `kappa` and `gamma0`
/// of `model` (mean ± standard deviation over configurations, the tasks' fits) and `q / omega`
/// of the refits with ensemble errors.
pub fn paper_table(store: &StoreContents, points: &[PointWavenumber], model: &str) -> Table {
    let mut t = Table::new(&["ω (paper)", "ω here", "κ paper", "κ here", "γ₀ paper", "γ₀ here", "q/ω paper", "q/ω here"]);
    for (w, k, g) in PAPER {
        let here = store
            .summary
            .points
            .iter()
            .filter(|p| p.axes.is_empty() && (p.omega - w).abs() <= PAPER_MATCH * w)
            .min_by(|a, b| (a.omega - w).abs().total_cmp(&(b.omega - w).abs()));
        let stats = here.and_then(|p| p.models.get(model));
        let wave = here.and_then(|p| {
            points
                .iter()
                .find(|q| q.model == model && q.axes.is_empty() && q.omega.to_bits() == p.omega.to_bits())
        });
        t.rows.push(vec![
            format!("{w:.2}"),
            here.map(|p| format!("{:.2}", p.omega)).unwrap_or_else(|| "not measured".into()),
            format!("{k:.2}"),
            stats.map(|s| pm(&s.kappa)).unwrap_or_else(|| "–".into()),
            format!("{g:.2}"),
            stats.map(|s| pm(&s.gamma0)).unwrap_or_else(|| "–".into()),
            fixed((k * k + w * w).sqrt() / w, 3),
            wave.map(|p| crate::wavenumber::mean_std_text(&p.q_over_omega, 3)).unwrap_or_else(|| "–".into()),
        ]);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wavenumber::Weights;
    use kappa_analysis::Stat;

    /// A point whose `n` refits give `kappa^2 = mean ± std` and `q / omega` to match.
    fn point(omega: f64, mean: f64, std: f64, n: usize) -> PointWavenumber {
        let ms = |mean: f64, std: f64| Stat::from_moments(n, mean, std);
        PointWavenumber {
            omega,
            axes: BTreeMap::new(),
            model: "exact".into(),
            weights: if n >= 3 { Weights::Ensemble { configs: n } } else { Weights::Task },
            kappa: ms(mean.max(0.0).sqrt(), std),
            gamma0: ms(0.5, 0.1),
            bounded_chi2_dof: ms(1.0, 0.2),
            q_over_omega: ms((mean + omega * omega).sqrt() / omega, 0.01),
            kappa2: ms(mean, std),
            damping: ms(0.5 * omega, 0.1),
            chi2_dof: ms(1.0, 0.2),
            unusable: 0,
        }
    }

    #[test]
    fn a_kappa2_within_its_errors_everywhere_reads_as_an_unscreened_elastic_wave() {
        // sigma = 0.9 / sqrt(9) = 0.3: z = 0.4 / 0.3 = 1.33 at the largest.
        let v = verdict(&[point(1.9, 0.4, 0.9, 9), point(4.44, -0.3, 0.9, 9)], "exact");
        assert!(v.contains("compatible with 0 at every ω (largest |κ²|/σ = 1.3, at ω = 1.90)"), "{v}");
        assert!(v.contains("a damped elastic wave at the measured c_d, without screening"), "{v}");
        assert!(!v.contains("screened at every") && !v.contains("negative"), "{v}");
        assert!(v.contains("The paper reports κ ≈ ω (κ/ω = 0.95–1.03 at ω = 1.90, 4.44, 6.34"), "{v}");
    }

    #[test]
    fn a_significant_positive_kappa2_at_every_frequency_reads_as_screening_with_its_kappa_over_omega() {
        // kappa = omega at both points: kappa^2 = omega^2, sigma = 0.3.
        let v = verdict(&[point(2.0, 4.0, 0.9, 9), point(4.0, 16.0, 0.9, 9)], "exact");
        assert!(
            v.contains("positive at ω = 2.00 and 4.00 (up to κ²/σ = 53.3 at ω = 4.00, where κ = √κ² = 4.00 = 1.00 ω)"),
            "{v}"
        );
        assert!(v.contains("the profiles are screened at every frequency, with κ/ω = 1.00–1.00"), "{v}");
        assert!(v.contains("q/ω = 1.414 ± 0.000"), "{v}");
        assert!(!v.contains("without screening") && !v.contains("compatible with 0 at every"), "{v}");
    }

    #[test]
    fn a_mixed_store_names_where_screening_is_significant_and_where_kappa2_is_negative() {
        let v = verdict(&[point(1.0, 1.2, 0.6, 9), point(2.5, 0.1, 0.6, 9), point(6.34, -3.0, 1.2, 9)], "exact");
        assert!(v.contains("compatible with 0 at ω = 2.50 (|κ²|/σ ≤ 0.5)"), "{v}");
        assert!(v.contains("positive at ω = 1.00 (up to κ²/σ = 6.0"), "{v}");
        assert!(v.contains("negative at ω = 6.34 (down to κ²/σ = -7.5 at ω = 6.34)"), "{v}");
        assert!(v.contains("screening is significant only at ω = 1.00"), "{v}");
        // q / omega = sqrt(6.34^2 - 3) / 6.34 = 0.962 at the negative point: 4% longer.
        assert!(
            v.contains("at the other frequencies the profiles are a damped wave without screening, up to 4% longer"),
            "{v}"
        );
    }

    #[test]
    fn a_significantly_negative_kappa2_reads_as_an_unscreened_wave_longer_than_the_elastic_one() {
        // q / omega = sqrt(16 - 4) / 4 = 0.866 at omega = 4: 1 / 0.866 - 1 = 15%.
        let v = verdict(&[point(1.9, 0.1, 0.9, 9), point(4.0, -4.0, 0.9, 9)], "exact");
        assert!(v.contains("negative at ω = 4.00 (down to κ²/σ = -13.3 at ω = 4.00)"), "{v}");
        assert!(v.contains("a damped wave without screening, up to 15% longer than the elastic one"), "{v}");
        assert!(!v.contains("positive"), "{v}");
    }

    #[test]
    fn a_store_with_further_axes_gets_a_verdict_per_series() {
        let at = |amp: f64, p: PointWavenumber| PointWavenumber {
            axes: BTreeMap::from([("protocol.amplitude".to_owned(), amp)]),
            ..p
        };
        let v = verdict(
            &[
                at(0.2, point(1.9, 0.1, 0.9, 9)),
                at(0.45, point(1.9, 4.0, 0.9, 9)),
                at(0.2, point(4.44, 0.2, 0.9, 9)),
            ],
            "exact",
        );
        assert!(v.contains("at protocol.amplitude = 0.2, κ² = q² − ω² is compatible with 0 at every ω"), "{v}");
        assert!(v.contains(". At protocol.amplitude = 0.45, κ² = q² − ω² is positive at ω = 1.90"), "{v}");
        assert!(!v.contains("no verdict"), "{v}");
    }

    #[test]
    fn one_configuration_per_frequency_gives_no_verdict_on_screening() {
        let v = verdict(&[point(1.9, 3.0, f64::NAN, 1)], "exact");
        assert!(
            v.contains("not judged at ω = 1.90 (fewer than two converged fits: no spread to judge by)"),
            "{v}"
        );
        assert!(v.contains("cannot tell screening from the scatter"), "{v}");
    }

    #[test]
    fn points_of_another_model_are_not_the_verdicts() {
        let mut other = point(1.9, 4.0, 0.9, 9);
        other.model = "closed".into();
        let v = verdict(&[other, point(4.44, 0.0, 0.9, 9)], "exact");
        assert!(v.contains("compatible with 0 at every ω") && v.contains("over 1 frequency"), "{v}");
    }
}
