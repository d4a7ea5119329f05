//! The force-field flags shared by the commands that simulate, and their resolution into
//! [`SimParams`].

use clap::Args;
use kappa_sim::{SimParams, WallModel};

/// Force field (defaults: docs/physics.md §2, the paper's LAMMPS runs).
#[derive(Args, Debug, Clone)]
pub struct ForceFieldArgs {
    /// Normal stiffness K_n [force/length^2] (LAMMPS gran/hertz/history Kn).
    #[arg(long, default_value_t = 2e4, value_name = "KN")]
    pub kn: f64,
    /// Normal damping gamma_n [1/(time length)] (LAMMPS gamma_n).
    #[arg(long, default_value_t = 500.0, value_name = "GAMMA")]
    pub gamma_n: f64,
    /// Viscous drag nu [mass/time] on every disk (LAMMPS fix viscous); 0 for none.
    #[arg(long, default_value_t = 0.9, value_name = "NU")]
    pub nu: f64,
    /// Verlet-list skin [length] (LAMMPS neighbor skin).
    #[arg(long, default_value_t = 0.3, value_name = "SKIN")]
    pub skin: f64,
    /// Clamp contact forces at zero when damping would make them attractive (LAMMPS
    /// limit_damping; off by default, as in LAMMPS).
    #[arg(long)]
    pub limit_damping: bool,
}

impl ForceFieldArgs {
    /// The simulator's parameters with time step `dt` [time]; the LAMMPS wall model, since
    /// these runs must match LAMMPS.
    pub fn params(&self, dt: f64) -> SimParams {
        SimParams {
            kn: self.kn,
            gamma_n: self.gamma_n,
            nu: self.nu,
            skin: self.skin,
            limit_damping: self.limit_damping,
            wall_model: WallModel::Lammps,
            dt,
            ..SimParams::default()
        }
    }
}
