//! The regime map of a store: where, over packing fraction, drive amplitude and training, the
//! profiles are screened (`kappa^2 > 0`) and how much the packing rearranged; the static
//! control (one inflation, `kappa^2` against `Delta`); where the inner wall loses contact.
//!
//! Made for any store whose tasks vary `system.phi`, `protocol.amplitude` or
//! `protocol.blocks`, or that holds static tasks (`docs/physics.md` §6, §10). Every number is
//! an ensemble over configurations: mean, sample standard deviation and the standard error of
//! the mean, `std / sqrt(n)`, from which a significance is the mean over its standard error.

use std::collections::BTreeMap;

use kappa_analysis::Stat;

use crate::figure::{Colour, Figure, Marker, Panel, Series};
use crate::store::StoreContents;
use crate::tables::{Table, fixed};
use crate::wavenumber::TaskWavenumber;

/// A move beyond this fraction of the small radius is a rearrangement (as the store's
/// activity columns count it, `kappa_analysis::ACTIVITY_THRESHOLD_RADII`).
pub const REARRANGED_RADII: f64 = kappa_analysis::ACTIVITY_THRESHOLD_RADII;

/// Configurations a significance needs to be shown or to count as a detection.
pub const MIN_SIGNIFICANCE_CONFIGS: usize = 3;

/// `mean ± sem` with `d` decimals, the mean alone for one value, "–" for none.
fn mean_sem_text(s: &Stat, d: usize) -> String {
    match s.count {
        0 => "–".into(),
        1 => fixed(s.mean, d),
        _ => format!("{} ± {}", fixed(s.mean, d), fixed(s.sem(), d)),
    }
}

/// A small non-negative number (a moved fraction) in scientific notation with two figures,
/// `0` for zero, `–` when not finite: fixed decimals would show one disk in 10,000 as zero.
pub fn scientific(v: f64) -> String {
    match v {
        v if !v.is_finite() => "–".into(),
        0.0 => "0".into(),
        v => format!("{v:.1e}"),
    }
}

/// [`Stat::significance`] to one decimal, or "–" with fewer than
/// [`MIN_SIGNIFICANCE_CONFIGS`] values (two values can agree by chance to a tiny spread).
pub fn significance_text(s: &Stat, reference: f64) -> String {
    if s.count < MIN_SIGNIFICANCE_CONFIGS {
        "–".into()
    } else {
        fixed(s.significance(reference), 1)
    }
}

/// One of a dynamic cell's numbers (an axis, or a figure drawn against one).
pub type CellValue = fn(&DynamicCell) -> f64;

/// The frequencies run at one (phi, amplitude, blocks) of the map, and the lowest at which
/// some configuration lost contact with the inner wall.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactOnset {
    /// Packing fraction.
    pub phi: f64,
    /// Drive amplitude `delta` \[length\].
    pub amplitude: f64,
    /// Training blocks `B`.
    pub blocks: u32,
    /// The frequencies run, in the map's order.
    pub omegas: Vec<f64>,
    /// The lowest frequency with contact lost (`None`: none).
    pub onset: Option<f64>,
}

/// One point of the dynamic map over its configurations.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicCell {
    /// Packing fraction.
    pub phi: f64,
    /// Drive amplitude `delta` \[length\].
    pub amplitude: f64,
    /// Training blocks.
    pub blocks: u32,
    /// Dimensionless frequency.
    pub omega: f64,
    /// Configurations with a result.
    pub done: usize,
    /// `q / omega` of the exact model's wavenumber fits.
    pub q_over_omega: Stat,
    /// `kappa^2 = q^2 - omega^2`.
    pub kappa2: Stat,
    /// `gamma0 omega`.
    pub damping: Stat,
    /// Configurations in which a stationarity snapshot minimized to another equilibrium
    /// (a disk moved by more than a tenth of the small radius): rearranged while driven.
    pub rearranged: usize,
    /// Configurations with the `ContactLost` flag.
    pub contact_lost: usize,
    /// Largest move of the last training block \[length\] (NaN untrained).
    pub last_block_max: Stat,
    /// Configurations with a stroboscopic record (results from before it have none).
    pub strobe_recorded: usize,
    /// Configurations in which some disk moved by more than a tenth of the small radius from
    /// one analysed period's end to the next, at the same drive phase: irreversible while
    /// driven (the stationarity count above also counts a relaxation into a neighbouring
    /// equilibrium once the drive stops).
    pub irreversible: usize,
    /// Per configuration with a record, the mean over its analysed periods of the fraction
    /// of disks that moved so.
    pub strobe_moved: Stat,
}

/// One point of the static control over its configurations.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticCell {
    /// Packing fraction.
    pub phi: f64,
    /// Inflation `Delta` \[length\].
    pub inflate: f64,
    /// `kappa^2` of the free-amplitude fits \[1/r_out^2\].
    pub kappa2: Stat,
    /// Mean per-configuration significance `kappa2 / kappa2_err` (the fit's own errors).
    pub fit_significance: Stat,
    /// Fraction of the non-rattlers whose non-affine move exceeded the threshold.
    pub moved_fraction: Stat,
}

/// The map of a store.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RegimeMap {
    /// Dynamic points, ordered by (blocks, amplitude, phi, omega).
    pub dynamic: Vec<DynamicCell>,
    /// Static points, ordered by (phi, inflate).
    pub statics: Vec<StaticCell>,
    /// Per configuration seed, the significance `kappa2 / kappa2_err` of its static fits over
    /// every (phi, Delta): whether a configuration's sign of `kappa^2` is its own (the seeds of
    /// different phi are drawn from the same random-number stream).
    pub static_by_seed: Vec<SeedStatics>,
}

/// One configuration seed's static fits over every (phi, Delta).
#[derive(Debug, Clone, PartialEq)]
pub struct SeedStatics {
    /// The seed.
    pub seed: u64,
    /// The fits' own significances `kappa2 / kappa2_err`.
    pub significance: Stat,
    /// Fits at or below -3 of their errors.
    pub below: usize,
    /// Fits at or above +3 of their errors.
    pub above: usize,
}

fn number(v: &serde_json::Value, pointer: &str) -> f64 {
    v.pointer(pointer).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN)
}

type Key = (u64, u64, u32, u64);

/// A dynamic cell's member: its result, its refit and its small radius (the scale of a
/// rearrangement), its parameters read once.
type Member<'a> = (&'a kappa_store::StoredResult, Option<&'a TaskWavenumber>, f64);

impl RegimeMap {
    /// The map of `store`, with the exact model's wavenumber refits `waves` (`None` when the
    /// store varies none of the map's axes and holds no static task).
    pub fn of(store: &StoreContents, waves: &[TaskWavenumber]) -> Option<Self> {
        Self::build(store, waves, false)
    }

    /// The map of every task of `store`, whether or not it varies the map's axes (for a
    /// store that only adds frequencies to a map's point, such as its contact-loss scan).
    pub fn of_all(store: &StoreContents, waves: &[TaskWavenumber]) -> Self {
        Self::build(store, waves, true).unwrap_or_default()
    }

    fn build(store: &StoreContents, waves: &[TaskWavenumber], all: bool) -> Option<Self> {
        let mut dynamic: BTreeMap<Key, Vec<Member<'_>>> = BTreeMap::new();
        let mut statics: BTreeMap<(u64, u64), Vec<&kappa_store::StoredResult>> = BTreeMap::new();
        let mut axes_seen = false;
        for t in store.done() {
            let r = t.done().expect("done");
            let params: serde_json::Value = serde_json::from_str(&r.params_json).unwrap_or_default();
            let phi = number(&params, "/system/phi");
            if r.result.statics.is_some() {
                statics
                    .entry((phi.to_bits(), number(&params, "/protocol/inflate").to_bits()))
                    .or_default()
                    .push(r);
                continue;
            }
            axes_seen |= all
                || ["system.phi", "protocol.amplitude", "protocol.blocks"]
                    .iter()
                    .any(|a| t.task.axes.contains_key(*a));
            let key = (
                phi.to_bits(),
                number(&params, "/protocol/amplitude").to_bits(),
                number(&params, "/protocol/blocks") as u32,
                t.task.omega.to_bits(),
            );
            let wave = waves
                .iter()
                .find(|w| w.model == "exact" && w.seed == t.task.seed && w.omega == t.task.omega && w.axes == t.task.axes);
            dynamic.entry(key).or_default().push((r, wave, number(&params, "/system/radius_small")));
        }
        if !axes_seen && statics.is_empty() {
            return None;
        }
        let mut map = RegimeMap::default();
        if axes_seen {
            for ((phi, amplitude, blocks, omega), members) in dynamic {
                let fits: Vec<_> = members
                    .iter()
                    .filter_map(|(_, w, _)| w.and_then(|w| w.fit.as_ref().ok()))
                    .filter(|f| f.converged())
                    .collect();
                map.dynamic.push(DynamicCell {
                    phi: f64::from_bits(phi),
                    amplitude: f64::from_bits(amplitude),
                    blocks,
                    omega: f64::from_bits(omega),
                    done: members.len(),
                    q_over_omega: Stat::from_iter(fits.iter().map(|f| f.q / f.omega)),
                    kappa2: Stat::from_iter(fits.iter().map(|f| f.kappa2)),
                    damping: Stat::from_iter(fits.iter().map(|f| f.damping)),
                    rearranged: members
                        .iter()
                        .filter(|(r, _, small)| r.result.stationarity.iter().any(|s| s.max_distance > REARRANGED_RADII * small))
                        .count(),
                    contact_lost: members
                        .iter()
                        .filter(|(r, _, _)| r.result.flags.iter().any(|f| matches!(f, kappa_store::records::Flag::ContactLost { .. })))
                        .count(),
                    last_block_max: Stat::from_iter(members.iter().filter_map(|(r, _, _)| r.result.training.last().map(|b| b.max_displacement))),
                    strobe_recorded: members.iter().filter(|(r, _, _)| !r.result.stroboscopic.is_empty()).count(),
                    irreversible: members
                        .iter()
                        .filter(|(r, _, small)| r.result.stroboscopic.iter().any(|s| s.max_distance > REARRANGED_RADII * small))
                        .count(),
                    strobe_moved: Stat::from_iter(members.iter().filter_map(|(r, _, _)| {
                        let f: Vec<f64> = r.result.stroboscopic.iter().filter_map(|s| s.activity.as_ref().map(|a| a.fraction)).collect();
                        (!f.is_empty()).then(|| f.iter().sum::<f64>() / f.len() as f64)
                    })),
                });
            }
            map.dynamic.sort_by(|a, b| {
                (a.blocks, a.amplitude, a.phi, a.omega)
                    .partial_cmp(&(b.blocks, b.amplitude, b.phi, b.omega))
                    .expect("finite axes")
            });
        }
        let mut by_seed: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for r in statics.values().flatten() {
            let s = r.result.statics.as_ref().expect("static");
            by_seed.entry(r.seed).or_default().push(s.fit.kappa2 / s.fit.kappa2_err);
        }
        map.static_by_seed = by_seed
            .into_iter()
            .map(|(seed, v)| SeedStatics {
                seed,
                below: v.iter().filter(|s| **s <= -3.0).count(),
                above: v.iter().filter(|s| **s >= 3.0).count(),
                significance: Stat::from_iter(v),
            })
            .collect();
        for ((phi, inflate), members) in statics {
            let s: Vec<_> = members.iter().filter_map(|r| r.result.statics.as_ref()).collect();
            map.statics.push(StaticCell {
                phi: f64::from_bits(phi),
                inflate: f64::from_bits(inflate),
                kappa2: Stat::from_iter(s.iter().map(|s| s.fit.kappa2)),
                fit_significance: Stat::from_iter(s.iter().map(|s| s.fit.kappa2 / s.fit.kappa2_err)),
                moved_fraction: Stat::from_iter(s.iter().map(|s| s.activity.fraction)),
            });
        }
        map.statics
            .sort_by(|a, b| (a.phi, a.inflate).partial_cmp(&(b.phi, b.inflate)).expect("finite axes"));
        Some(map)
    }

    /// Per (phi, amplitude, blocks): the frequencies run and the lowest at which some
    /// configuration lost contact with the inner wall.
    pub fn contact_onsets(&self) -> Vec<ContactOnset> {
        let mut out: Vec<ContactOnset> = Vec::new();
        for c in &self.dynamic {
            let same = |o: &ContactOnset| (o.phi, o.amplitude, o.blocks) == (c.phi, c.amplitude, c.blocks);
            let o = match out.iter().position(same) {
                Some(k) => &mut out[k],
                None => {
                    out.push(ContactOnset {
                        phi: c.phi,
                        amplitude: c.amplitude,
                        blocks: c.blocks,
                        omegas: Vec::new(),
                        onset: None,
                    });
                    out.last_mut().expect("pushed")
                }
            };
            o.omegas.push(c.omega);
            if c.contact_lost > 0 {
                o.onset = Some(o.onset.map_or(c.omega, |w: f64| w.min(c.omega)));
            }
        }
        out
    }

    /// The dynamic cell with the most significant `kappa^2 > 0`, if any has an error.
    pub fn most_screened(&self) -> Option<&DynamicCell> {
        self.dynamic
            .iter()
            .filter(|c| c.kappa2.significance(0.0).is_finite())
            .max_by(|a, b| a.kappa2.significance(0.0).total_cmp(&b.kappa2.significance(0.0)))
    }

    /// The dynamic table.
    pub fn dynamic_table(&self) -> Table {
        let mut t = Table::new(&[
            "φ",
            "δ",
            "B",
            "ω",
            "n",
            "q/ω",
            "(q/ω − 1)/σ",
            "κ²",
            "κ²/σ",
            "γ₀ω",
            "rearranged",
            "contact lost",
            "last block max move",
            "irreversible (stroboscopic)",
            "moved per period",
        ]);
        for c in &self.dynamic {
            t.rows.push(vec![
                fixed(c.phi, 3),
                fixed(c.amplitude, 2),
                c.blocks.to_string(),
                fixed(c.omega, 2),
                c.done.to_string(),
                mean_sem_text(&c.q_over_omega, 3),
                significance_text(&c.q_over_omega, 1.0),
                mean_sem_text(&c.kappa2, 2),
                significance_text(&c.kappa2, 0.0),
                mean_sem_text(&c.damping, 3),
                format!("{}/{}", c.rearranged, c.done),
                format!("{}/{}", c.contact_lost, c.done),
                mean_sem_text(&c.last_block_max, 3),
                if c.strobe_recorded == 0 {
                    "–".into()
                } else {
                    format!("{}/{}", c.irreversible, c.strobe_recorded)
                },
                match c.strobe_moved.count {
                    0 => "–".into(),
                    1 => scientific(c.strobe_moved.mean),
                    _ => format!("{} ± {}", scientific(c.strobe_moved.mean), scientific(c.strobe_moved.sem())),
                },
            ]);
        }
        t
    }

    /// The static table.
    pub fn static_table(&self) -> Table {
        let mut t = Table::new(&["φ", "Δ", "n", "κ² [1/r_out²]", "κ²/σ (ensemble)", "mean κ²/σ (per fit)", "moved fraction"]);
        for c in &self.statics {
            t.rows.push(vec![
                fixed(c.phi, 3),
                fixed(c.inflate, 2),
                c.kappa2.count.to_string(),
                mean_sem_text(&c.kappa2, 2),
                significance_text(&c.kappa2, 0.0),
                fixed(c.fit_significance.mean, 1),
                mean_sem_text(&c.moved_fraction, 3),
            ]);
        }
        t
    }

    /// The contact-loss table.
    pub fn contact_table(&self) -> Table {
        let mut t = Table::new(&["φ", "δ", "B", "ω run", "lowest ω with contact lost"]);
        for o in self.contact_onsets() {
            t.rows.push(vec![
                fixed(o.phi, 3),
                fixed(o.amplitude, 2),
                o.blocks.to_string(),
                o.omegas.iter().map(|w| fixed(*w, 2)).collect::<Vec<_>>().join(", "),
                o.onset.map_or("none".into(), |w| fixed(w, 2)),
            ]);
        }
        t
    }

    /// CSV of a table.
    pub fn csv(table: &Table) -> String {
        let mut out = table.header.join(",") + "\n";
        for r in &table.rows {
            out.push_str(&r.iter().map(|c| crate::figure::csv_field(c)).collect::<Vec<_>>().join(","));
            out.push('\n');
        }
        out
    }

    /// The map's figures: `q/omega` and `gamma0 omega` over phi (one panel per omega), the
    /// rearranged fraction, the static `kappa^2` against `Delta`.
    pub fn figures(&self) -> Vec<Figure> {
        let mut figs = Vec::new();
        if !self.dynamic.is_empty() {
            figs.push(self.dynamic_figure("map_q", "M1", "q/ω over the regime map", "q / ω − 1", |c| {
                (c.q_over_omega.mean - 1.0, c.q_over_omega.sem())
            }));
            figs.push(self.dynamic_figure("map_damping", "M2", "γ₀ω over the regime map", "γ₀ω", |c| {
                (c.damping.mean, c.damping.sem())
            }));
            figs.push(self.dynamic_figure(
                "map_rearranged",
                "M3",
                "Rearranged while driven",
                "fraction of configurations rearranged",
                |c| (c.rearranged as f64 / c.done.max(1) as f64, f64::NAN),
            ));
        }
        if !self.statics.is_empty() {
            figs.push(self.static_figure());
        }
        figs
    }

    fn dynamic_figure(&self, id: &str, number: &str, title: &str, y_label: &str, y: impl Fn(&DynamicCell) -> (f64, f64)) -> Figure {
        let distinct = |f: fn(&DynamicCell) -> f64| {
            let mut v: Vec<f64> = self.dynamic.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        // Over phi, a panel per omega; a store at one phi (an amplitude or frequency scan) is
        // drawn over omega instead, in one panel.
        let by_phi = distinct(|c| c.phi).len() > 1;
        let (panel_of, x_of, x_label, spread): (CellValue, CellValue, &str, f64) = if by_phi {
            (|c| c.omega, |c| c.phi, "packing fraction φ", 0.002)
        } else {
            (|c| c.phi, |c| c.omega, "frequency ω", 0.06)
        };
        let mut lines: Vec<(f64, u32)> = self.dynamic.iter().map(|c| (c.amplitude, c.blocks)).collect();
        lines.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        lines.dedup();
        let amps: Vec<f64> = distinct(|c| c.amplitude);
        let colours = [Colour::BLUE, Colour::RED, Colour::PURPLE, Colour::ORANGE, Colour::GREEN, Colour::BROWN];
        let panels = distinct(panel_of)
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let name = if by_phi { format!("ω = {}", fixed(v, 2)) } else { format!("φ = {v}") };
                let mut p = Panel::new(format!("({}) {name}", (b'a' + k as u8) as char), x_label, y_label);
                for (i, &(amp, blocks)) in lines.iter().enumerate() {
                    let cells: Vec<&DynamicCell> = self
                        .dynamic
                        .iter()
                        .filter(|c| panel_of(c) == v && c.amplitude == amp && c.blocks == blocks)
                        .collect();
                    let (ys, es): (Vec<f64>, Vec<f64>) = cells.iter().map(|c| y(c)).unzip();
                    let err = es.iter().any(|e| e.is_finite()).then_some(es);
                    let marker = if blocks == 0 { Marker::Circle } else { Marker::Square };
                    let colour = colours[amps.iter().position(|a| *a == amp).unwrap_or(0) % colours.len()];
                    p.series.push(
                        Series::points(
                            if k == 0 { format!("δ = {amp}, B = {blocks}") } else { String::new() },
                            colour,
                            marker,
                            cells.iter().map(|c| x_of(c)).collect(),
                            ys,
                            err,
                        )
                        .shifted(spread * (i as f64 - (lines.len() as f64 - 1.0) / 2.0)),
                    );
                }
                p
            })
            .collect();
        let layout = if by_phi {
            "against the packing fraction, one panel per frequency"
        } else {
            "against the frequency"
        };
        Figure {
            id: id.into(),
            number: number.into(),
            title: title.into(),
            caption: format!(
                "{title} {layout}; colours: drive amplitude δ; circles untrained (B = 0), squares trained (B blocks). Error bars: standard error of the mean over configurations (none where fewer than two). Markers are set side by side for display; the CSV holds the true values."
            ),
            panels,
        }
    }

    fn static_figure(&self) -> Figure {
        let mut phis: Vec<f64> = self.statics.iter().map(|c| c.phi).collect();
        phis.sort_by(f64::total_cmp);
        phis.dedup();
        let colours = [Colour::BLUE, Colour::ORANGE, Colour::RED, Colour::GREEN, Colour::PURPLE, Colour::BROWN];
        let mut a = Panel::new("(a) static κ²", "inflation Δ [length]", "κ² [1/r_out²]");
        let mut b = Panel::new("(b) disks moved non-affinely", "inflation Δ [length]", "moved fraction");
        for (i, &phi) in phis.iter().enumerate() {
            let cells: Vec<&StaticCell> = self.statics.iter().filter(|c| c.phi == phi).collect();
            let x: Vec<f64> = cells.iter().map(|c| c.inflate).collect();
            let colour = colours[i % colours.len()];
            a.series.push(Series::points(
                format!("φ = {phi}"),
                colour,
                Marker::Circle,
                x.clone(),
                cells.iter().map(|c| c.kappa2.mean).collect(),
                Some(cells.iter().map(|c| c.kappa2.sem()).collect()),
            ));
            b.series.push(Series::points(
                String::new(),
                colour,
                Marker::Circle,
                x,
                cells.iter().map(|c| c.moved_fraction.mean).collect(),
                Some(cells.iter().map(|c| c.moved_fraction.sem()).collect()),
            ));
        }
        Figure {
            id: "map_static".into(),
            number: "M4".into(),
            title: "The static control: one inflation".into(),
            caption: "(a) κ² of the static screened fit (both amplitudes free) against the inflation Δ, one colour per packing fraction: mean over configurations, error bars the standard error of the mean; κ² > 0 is screening, < 0 anti-screening. (b) Fraction of the non-rattlers whose non-affine move exceeded a tenth of the small radius.".into(),
            panels: vec![a, b],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_contact_onset_is_the_lowest_frequency_any_configuration_lost_contact() {
        let cell = |omega: f64, lost: usize| DynamicCell {
            phi: 0.88,
            amplitude: 0.2,
            blocks: 10,
            omega,
            done: 3,
            q_over_omega: Stat::of(&[]),
            kappa2: Stat::of(&[]),
            damping: Stat::of(&[]),
            rearranged: 0,
            contact_lost: lost,
            last_block_max: Stat::of(&[]),
            strobe_recorded: 0,
            irreversible: 0,
            strobe_moved: Stat::of(&[]),
        };
        let map = RegimeMap {
            dynamic: vec![cell(1.9, 0), cell(8.0, 1), cell(9.5, 3), cell(12.7, 3)],
            ..RegimeMap::default()
        };
        let onsets = map.contact_onsets();
        assert_eq!(onsets.len(), 1);
        assert_eq!(onsets[0].omegas, vec![1.9, 8.0, 9.5, 12.7]);
        assert_eq!(onsets[0].onset, Some(8.0));
        let none = RegimeMap {
            dynamic: vec![cell(1.9, 0)],
            ..RegimeMap::default()
        };
        assert_eq!(none.contact_onsets()[0].onset, None);
    }
}
