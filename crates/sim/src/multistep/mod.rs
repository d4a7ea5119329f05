//! Runs of many steps ([`run`]): each step's fused force pass, or sweeps of several steps over
//! the disks ([`sweep`]) on one thread or two ([`rounds`], [`halves`]), step by step in
//! [`waves`]; the wall's schedule ([`schedule`]) and the restart from the last build when a
//! sweep crossed a list check ([`restart`]); the settings and limits ([`settings`]).

pub(crate) mod halves;
pub(crate) mod restart;
pub(crate) mod rounds;
pub(crate) mod run;
pub(crate) mod schedule;
pub(crate) mod settings;
pub(crate) mod sweep;
pub(crate) mod waves;
