//! The walls as a force pass sees them: their loads ([`load`]), one wall's contact law for a
//! disk ([`side`]) and the same law 8 disks at a time with AVX-512 ([`avx512`]).

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;
pub(crate) mod load;
pub(crate) mod side;

pub use load::{LoadObserver, WallLoad, WallLoads};
pub(crate) use side::{WallContact, WallSide};
