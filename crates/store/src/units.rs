//! The one table of units: for every quantity kappa stores or takes as a parameter, its unit
//! string and a long name, so the same quantity carries the same unit everywhere.
//!
//! Unit strings follow the CF conventions' (udunits) syntax, with kappa's own base units:
//! `length` is the LAMMPS `lj` length of the packing (the disk radii are 0.5 and 0.7),
//! `mass` the disk mass, `time` the unit derived from them and the Hertz stiffness, `force`
//! and `energy` the matching `lj` units (docs/physics.md, "Units"). A quantity normalized by
//! the outer radius is in `r_out` (`chi = r / r_out`, the profiles), a wavenumber of the
//! theory in `1/r_out`; dimensionless numbers (`omega = Omega t_c`, ratios, counts, indices)
//! are `1`, as CF writes them; times of day are `seconds since 1970-01-01 00:00:00 UTC`.
//!
//! The store writes every dataset with the attributes `units` and `long_name` from here, and
//! every numeric attribute `x` with a sibling string attribute `x_units`
//! ([`crate::h5::H5Group::set_f64_in`]). [`lookup`] finds a quantity by name: a stored name
//! (`omega`, `kappa`, `fire_max_force`) or a sweep-file key (`system.gamma_n`).

/// A quantity: its name, unit and long name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quantity {
    /// The name: the stored object's name where it is unique, else a qualified one
    /// (`band_count` for a profile's `count`), or the sweep-file key (`system.gamma_n`).
    pub name: &'static str,
    /// The unit string (CF syntax, kappa's base units; `1` when dimensionless).
    pub units: &'static str,
    /// A description for plots and tables (CF `long_name`).
    pub long_name: &'static str,
}

macro_rules! quantities {
    ($($(#[$doc:meta])* $ident:ident = $name:literal, $units:literal, $long:literal;)*) => {
        $($(#[$doc])* pub const $ident: Quantity = Quantity { name: $name, units: $units, long_name: $long };)*
        /// Every quantity of the table, in the order written here.
        pub const ALL: &[Quantity] = &[$($ident),*];
    };
}

quantities! {
    // --- a task: frequencies, speeds, radii, steps -------------------------------------------
    SEED = "seed", "1", "configuration seed";
    OMEGA = "omega", "1", "dimensionless drive frequency omega = Omega t_c";
    OMEGA_PHYS = "omega_phys", "1/time", "drive angular frequency Omega";
    C_D = "c_d", "length/time", "dilatational sound speed c_d";
    T_C = "t_c", "time", "unit of time t_c = r_out / c_d";
    R_OUT = "r_out", "length", "outer wall radius";
    R_IN = "r_in", "length", "inner wall radius";
    V_IN = "v_in", "length/time", "inner wall radial velocity, outward positive";
    R_IN_REF = "r_in_ref", "length", "inner wall radius of the reference, r0 + Delta";
    DT = "dt", "time", "time step";
    DT_MAX = "dt_max", "time", "largest time step of the packing";
    STEPS_PER_PERIOD = "steps_per_period", "1", "time steps per drive period";
    PARTICLE_STEPS = "particle_steps", "1", "disk-steps integrated";
    STEP = "step", "1", "time steps taken";
    // --- provenance ----------------------------------------------------------------------------
    STARTED_UNIX = "started_unix", "seconds since 1970-01-01 00:00:00 UTC", "start of the job";
    FINISHED_UNIX = "finished_unix", "seconds since 1970-01-01 00:00:00 UTC", "end of the job";
    WALL_SECONDS = "wall_seconds", "s", "wall-clock time of the job";
    // --- cost (`/cost`: per job, summed over its sessions, and per phase) ---------------------
    COST_SESSIONS = "cost_sessions", "1", "runs the job took (one, plus one per resume)";
    COST_WALL_SECONDS = "cost_wall_seconds", "s", "wall-clock time of the job, summed over its sessions";
    CPU_SECONDS = "cpu_seconds", "s", "CPU time of the job's threads";
    PHASE_WALL_SECONDS = "phase_wall_seconds", "s", "wall-clock time of the phase";
    PHASE_CPU_SECONDS = "phase_cpu_seconds", "s", "CPU time of the phase's threads";
    DRIVE_PARTICLE_STEPS = "drive_particle_steps", "1", "disk-steps of driving (disks times drive steps)";
    COST_DISKS = "cost_disks", "1", "disks the phase works on";
    // --- flags ---------------------------------------------------------------------------------
    FLAG_COUNT = "flag_count", "1", "flags raised";
    MAX_DISPLACEMENT = "max_displacement", "length", "largest displacement from the previous equilibrium";
    RMS_DISPLACEMENT = "rms_displacement", "length", "rms displacement from the previous equilibrium";
    MAX_FORCE = "max_force", "force", "largest force on a disk";
    SNAPSHOT = "snapshot", "1", "stationarity snapshot";
    MAX_DISTANCE = "max_distance", "length", "largest distance from the reference equilibrium";
    RMS_DISTANCE = "rms_distance", "length", "rms distance from the reference equilibrium";
    STROBE_MAX_DISTANCE = "strobe_max_distance", "length", "largest distance from the configuration one drive period earlier";
    STROBE_RMS_DISTANCE = "strobe_rms_distance", "length", "rms distance from the configuration one drive period earlier";
    MIN_CONTACTS = "min_contacts", "1", "fewest inner-wall contacts";
    REFERENCE_CONTACTS = "reference_contacts", "1", "inner-wall contacts of the reference";
    HARMONIC_RATIO = "harmonic_ratio", "1", "|u_2omega| / |u_omega|";
    AZIMUTHAL_RATIO = "azimuthal_ratio", "1", "azimuthal / radial amplitude at omega";
    // --- profiles ------------------------------------------------------------------------------
    CHI = "chi", "r_out", "band centre, chi = r / r_out";
    CHI_LO = "chi_lo", "r_out", "band inner edge";
    CHI_HI = "chi_hi", "r_out", "band outer edge";
    CHI_MEAN = "chi_mean", "r_out", "mean reference chi of the band's disks";
    BAND_COUNT = "band_count", "1", "disks per band";
    SAMPLES = "samples", "1", "displacement samples used";
    PERIODS = "periods", "1", "drive periods covered";
    LOCKIN_C = "c", "r_out", "lock-in offset c of u = c + f sin(omega tau) + g cos(omega tau)";
    LOCKIN_F = "f", "r_out", "lock-in sine amplitude f";
    LOCKIN_G = "g", "r_out", "lock-in cosine amplitude g";
    LOCKIN_C_ERR = "c_err", "r_out", "standard error of c";
    LOCKIN_F_ERR = "f_err", "r_out", "standard error of f";
    LOCKIN_G_ERR = "g_err", "r_out", "standard error of g";
    LOCKIN_F_ERR_PERIODS = "f_err_periods", "r_out", "standard error of f from the scatter of per-period fits";
    LOCKIN_G_ERR_PERIODS = "g_err_periods", "r_out", "standard error of g from the scatter of per-period fits";
    RMS_RESIDUAL = "rms_residual", "r_out", "rms residual of the lock-in fit";
    // --- fits ----------------------------------------------------------------------------------
    FIT_INDEX = "fit_index", "1", "order of the fit";
    KAPPA = "kappa", "1/r_out", "screening parameter kappa";
    KAPPA_ERR = "kappa_err", "1/r_out", "standard error of kappa";
    GAMMA0 = "gamma0", "1", "dissipation prefactor gamma0";
    GAMMA0_ERR = "gamma0_err", "1", "standard error of gamma0";
    EPS = "eps", "1", "exponent of gamma(chi) = gamma0 (chi / chi_in)^eps";
    DELTA1 = "delta1", "r_out", "boundary value delta1";
    DELTA2 = "delta2", "r_out", "boundary value delta2";
    CHI_IN = "chi_in", "r_out", "inner boundary chi_in";
    CHI2_DOF = "chi2_dof", "1", "chi^2 per degree of freedom";
    DOF = "dof", "1", "degrees of freedom";
    // --- diagnostics ---------------------------------------------------------------------------
    REFERENCE_INNER_CONTACTS = "reference_inner_contacts", "1", "disks touching the inner wall in the reference";
    FIRE_ITERATIONS = "fire_iterations", "1", "FIRE iterations";
    FIRE_FORCE_EVALUATIONS = "force_evaluations", "1", "force evaluations of the minimization";
    FIRE_MAX_FORCE = "fire_max_force", "force", "largest force after the minimization";
    FIRE_ENERGY = "fire_energy", "energy", "Hertz energy after the minimization";
    FIRE_CONVERGED = "fire_converged", "1", "whether the minimization converged";
    RELATIVE_ENERGY_CHANGE = "relative_energy_change", "1", "relative energy change of the last iteration";
    BLOCK = "block", "1", "training block";
    PERIOD = "period", "1", "analysed drive period";
    MIN_INNER_CONTACTS = "min_inner_contacts", "1", "fewest inner-wall contacts in the period";
    MAX_INNER_CONTACTS = "max_inner_contacts", "1", "most inner-wall contacts in the period";
    MIN_INNER_FORCE = "min_inner_force", "force", "smallest total normal force on the inner wall";
    MAX_INNER_FORCE = "max_inner_force", "force", "largest total normal force on the inner wall";
    MEAN_INNER_FORCE = "mean_inner_force", "force", "mean total normal force on the inner wall";
    MEASURE_STEP = "measure_step", "1", "step of the measurement the snapshot was taken at";
    DRIVE_PHASE = "drive_phase", "rad", "drive phase of the snapshot";
    // --- plastic activity and the static experiment ----------------------------------------
    MOVED = "moved", "1", "disks whose equilibrium moved beyond the threshold";
    MOVED_FRACTION = "moved_fraction", "1", "fraction of the disks whose equilibrium moved beyond the threshold";
    MOVED_THRESHOLD = "moved_threshold", "length", "threshold of a move";
    MOVED_MAX = "moved_max", "length", "largest move of an equilibrium";
    MOVED_RMS = "moved_rms", "length", "rms move of the equilibria";
    MOVED_QUANTILE = "moved_quantile", "length", "quantile of the moves of the equilibria";
    QUANTILE_LEVEL = "quantile_level", "1", "level of a quantile";
    INFLATE = "inflate", "length", "inflation Delta of the inner wall";
    STATIC_U = "u", "r_out", "band-mean radial displacement of the inflation u_r / r_out";
    STATIC_U_ERR = "u_err", "r_out", "standard error of the band-mean radial displacement";
    KAPPA2 = "kappa2", "1/r_out^2", "screening parameter squared kappa^2 (negative: anti-screening)";
    KAPPA2_ERR = "kappa2_err", "1/r_out^2", "standard error of kappa^2";
    CHI2_ELASTIC = "chi2_elastic", "1", "chi^2 of the elastic solution";
    DOF_ELASTIC = "dof_elastic", "1", "degrees of freedom of the elastic solution";
    // --- a packing -----------------------------------------------------------------------------
    DISK_ID = "id", "1", "disk id (the LAMMPS atom id)";
    X = "x", "length", "disk centre x (origin at the annulus centre)";
    Y = "y", "length", "disk centre y (origin at the annulus centre)";
    VX = "vx", "length/time", "disk velocity x";
    VY = "vy", "length/time", "disk velocity y";
    FX = "fx", "force", "force on the disk, x (last evaluation)";
    FY = "fy", "force", "force on the disk, y (last evaluation)";
    RADIUS = "radius", "length", "disk radius";
    MASS = "mass", "mass", "disk mass";
    DISKS = "n", "1", "disks";
    PHI = "phi", "1", "packing fraction";
    COMPRESSION_STEPS = "compression_steps", "1", "compression steps of the preparation";
    PAIR_CONTACTS = "pair_contacts", "1", "disk-disk contacts";
    INNER_WALL_CONTACTS = "inner_wall_contacts", "1", "inner-wall contacts";
    OUTER_WALL_CONTACTS = "outer_wall_contacts", "1", "outer-wall contacts";
    RATTLERS = "rattlers", "1", "rattlers (disks with fewer than 3 contacts)";
    MEAN_CONTACTS = "mean_contacts", "1", "mean contact number";
    MEAN_CONTACTS_NON_RATTLERS = "mean_contacts_non_rattlers", "1", "mean contact number of the non-rattlers";
    ISOSTATICITY = "isostaticity", "1", "contacts among non-rattlers over 2 N_nr - 1";
    // --- moduli --------------------------------------------------------------------------------
    LAMBDA = "lambda", "force/length", "Lame coefficient lambda";
    LAMBDA_ERR = "lambda_err", "force/length", "standard error of lambda";
    MU = "mu", "force/length", "shear modulus mu";
    MU_ERR = "mu_err", "force/length", "standard error of mu";
    BULK = "bulk", "force/length", "bulk modulus K = lambda + mu";
    BULK_ERR = "bulk_err", "force/length", "standard error of the bulk modulus";
    PRESSURE = "pressure", "force/length", "pressure";
    DENSITY = "density", "mass/length^2", "areal mass density rho";
    C_D_ERR = "c_d_err", "length/time", "standard error of c_d";
    SHEAR_ANISOTROPY = "shear_anisotropy", "1", "relative difference of the simple- and pure-shear moduli";
    ANNULUS_INFLATE = "annulus_inflate", "length", "inflation of the inner wall before the annulus measurement";
    // --- the summary ---------------------------------------------------------------------------
    KAPPA_MEAN = "kappa_mean", "1/r_out", "mean kappa over configurations";
    KAPPA_STD = "kappa_std", "1/r_out", "sample standard deviation of kappa over configurations";
    KAPPA_CI95 = "kappa_ci95", "1/r_out", "half-width of the Student-t 95% interval of the mean kappa";
    KAPPA_COUNT = "kappa_count", "1", "finite kappa fits of completed tasks";
    GAMMA0_MEAN = "gamma0_mean", "1", "mean gamma0 over configurations";
    GAMMA0_STD = "gamma0_std", "1", "sample standard deviation of gamma0 over configurations";
    GAMMA0_CI95 = "gamma0_ci95", "1", "half-width of the Student-t 95% interval of the mean gamma0";
    GAMMA0_COUNT = "gamma0_count", "1", "finite gamma0 fits of completed tasks";
    UNCONVERGED = "unconverged", "1", "fits that did not converge";
    KAPPA_INTERCEPT = "kappa_intercept", "1/r_out", "intercept of the linear trend of kappa in omega";
    KAPPA_SLOPE = "kappa_slope", "1/r_out", "slope of the linear trend of kappa in omega";
    KAPPA_INTERCEPT_ERR = "kappa_intercept_err", "1/r_out", "standard error of the kappa trend's intercept";
    KAPPA_SLOPE_ERR = "kappa_slope_err", "1/r_out", "standard error of the kappa trend's slope";
    KAPPA_COVARIANCE = "kappa_covariance", "1/r_out^2", "covariance of the kappa trend's intercept and slope";
    GAMMA0_INTERCEPT = "gamma0_intercept", "1", "intercept of the linear trend of gamma0 in omega";
    GAMMA0_SLOPE = "gamma0_slope", "1", "slope of the linear trend of gamma0 in omega";
    GAMMA0_INTERCEPT_ERR = "gamma0_intercept_err", "1", "standard error of the gamma0 trend's intercept";
    GAMMA0_SLOPE_ERR = "gamma0_slope_err", "1", "standard error of the gamma0 trend's slope";
    GAMMA0_COVARIANCE = "gamma0_covariance", "1", "covariance of the gamma0 trend's intercept and slope";
    CHI2 = "chi2", "1", "chi^2 of the fit";
    POINTS = "points", "1", "points of the fit";
    // --- sweep-file parameters (README, "Sweep files") -----------------------------------------
    SYSTEM_N = "system.n", "1", "number of disks N";
    SYSTEM_PHI = "system.phi", "1", "packing fraction";
    SYSTEM_R0 = "system.r0", "length", "initial inner radius r0";
    SYSTEM_RADIUS_SMALL = "system.radius_small", "length", "radius a of the small disks";
    SYSTEM_RADIUS_LARGE = "system.radius_large", "length", "radius b of the large disks";
    SYSTEM_MASS = "system.mass", "mass", "disk mass";
    SYSTEM_KN = "system.kn", "force/length^2", "Hertz stiffness K_n";
    /// The damping force is `m_eff gamma_n sqrt(d R_eff) v_n` (docs/physics.md §2).
    SYSTEM_GAMMA_N = "system.gamma_n", "1/(time length)", "normal damping gamma_n";
    SYSTEM_NU = "system.nu", "mass/time", "viscous drag nu (F = -nu v)";
    SYSTEM_DT = "system.dt", "time", "time step";
    PACKING_START_PHI = "packing.start_phi", "1", "packing fraction of the random start";
    PACKING_PHI_STEP = "packing.phi_step", "1", "packing-fraction increment of each compression step";
    PACKING_FORCE_TOLERANCE = "packing.force_tolerance", "force", "FIRE force tolerance";
    UNITS_MODULI_N = "units.moduli_n", "1", "disks in the periodic box of the moduli";
    UNITS_MODULI_STRAIN = "units.moduli_strain", "1", "strain amplitude of the moduli measurement";
    UNITS_ANNULUS_INFLATE = "units.annulus_inflate", "length", "inflation before the annulus measurement";
    PROTOCOL_INFLATE = "protocol.inflate", "length", "inflation Delta of the inner wall";
    PROTOCOL_AMPLITUDE = "protocol.amplitude", "length", "drive amplitude delta";
    PROTOCOL_BLOCKS = "protocol.blocks", "1", "training blocks";
    PROTOCOL_TRAIN_CYCLES = "protocol.train_cycles", "1", "drive periods per training block";
    PROTOCOL_MEASURE_CYCLES = "protocol.measure_cycles", "1", "measured drive periods";
    PROTOCOL_TRANSIENT_CYCLES = "protocol.transient_cycles", "1", "leading periods discarded";
    PROTOCOL_SAMPLES_PER_PERIOD = "protocol.samples_per_period", "1", "displacement samples per period";
    PROTOCOL_STATIONARITY_SNAPSHOTS = "protocol.stationarity_snapshots", "1", "stationarity snapshots";
    PROTOCOL_TRAIN_TOLERANCE = "protocol.train_tolerance", "length", "bound on the last block's largest displacement";
    PROTOCOL_STATIONARITY_TOLERANCE = "protocol.stationarity_tolerance", "length", "bound on a snapshot's distance from the reference";
    PROTOCOL_CONTACT_LOSS_FRACTION = "protocol.contact_loss_fraction", "1", "fraction of inner-wall contacts below which contact is lost";
    PROTOCOL_HARMONIC_TOLERANCE = "protocol.harmonic_tolerance", "1", "bound on the 2 omega / omega amplitude ratio";
    PROTOCOL_AZIMUTHAL_TOLERANCE = "protocol.azimuthal_tolerance", "1", "bound on the azimuthal / radial amplitude ratio";
    PROTOCOL_FIRE_ROUND_OFF = "protocol.fire_round_off", "1", "FIRE round-off factor";
    ANALYSIS_BANDS = "analysis.bands", "1", "radial bands";
    ANALYSIS_EPS = "analysis.eps", "1", "exponent of gamma(chi)";
}

/// The quantity called `name` (a stored name or a sweep-file key), if the table has it.
pub fn lookup(name: &str) -> Option<&'static Quantity> {
    ALL.iter().find(|q| q.name == name)
}

/// The unit string of `name`, if the table has it.
pub fn units_of(name: &str) -> Option<&'static str> {
    lookup(name).map(|q| q.units)
}

/// The unit of a time of day (`started_unix`, `finished_unix`): seconds since the Unix epoch.
pub const UNIX_TIME: &str = "seconds since 1970-01-01 00:00:00 UTC";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_quantity_has_one_entry_a_unit_and_a_long_name() {
        for (i, q) in ALL.iter().enumerate() {
            assert!(!q.units.is_empty() && !q.long_name.is_empty(), "{q:?}");
            assert!(ALL[..i].iter().all(|p| p.name != q.name), "{} twice", q.name);
        }
    }

    #[test]
    fn gamma_n_is_force_over_mass_sqrt_length_velocity() {
        // F = m gamma_n sqrt(d R) v: [mass length/time^2] = [mass] [gamma_n] [length] [length/time].
        assert_eq!(units_of("system.gamma_n"), Some("1/(time length)"));
        assert_eq!(lookup("omega").map(|q| q.units), Some("1"));
        assert_eq!(STARTED_UNIX.units, UNIX_TIME);
    }
}
