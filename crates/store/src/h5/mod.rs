//! HDF5 files: a small, safe layer over the `hdf5` crate (hdf5-metno, against the system
//! libhdf5) with atomic creation and a format version in every file.
//!
//! A file is written by an [`H5Writer`] under a temporary sibling name (the convention of
//! [`crate::atomic`]: `.<name>.tmp.<pid>`), closed, synced to stable storage and renamed over
//! its final name only on [`H5Writer::commit`]; a writer dropped without commit removes its
//! temporary, so no reader ever sees a half-written file. Every file carries the root
//! attribute `kappa_format` (unsigned integer): [`H5Reader::open`] refuses a file whose format
//! is newer than the one the caller supports, and [`H5Writer::create`] refuses to replace one.
//!
//! Values are stored in their native HDF5 types: `f64` as IEEE double (so NaN and infinities
//! round trip bit for bit), `u64`/`i64` as 64-bit integers, `bool` as the HDF5 enum
//! `FALSE = 0, TRUE = 1` (which h5py reads as `numpy.bool_`), strings as variable-length
//! UTF-8 (h5py reads `str`), JSON as such a string. Datasets are 1-D, contiguous,
//! uncompressed: result files are small, and any HDF5 tool reads them.
//!
//! Every file also carries the root attribute `content_sha256`: a SHA-256, in hex, over every
//! group, dataset and attribute but itself, in a canonical order (object paths sorted; each
//! value with its type and length), written by [`H5Writer::commit`] and checked by
//! [`H5Reader::verify`]. A flipped bit anywhere in a value, or a truncated file, fails the
//! check; a file from before the checksum existed has none and reads as
//! [`Integrity::Unverified`].
//!
//! All HDF5 calls go through the crate's one global lock; writing one file per task keeps
//! that from mattering. HDF5's own file locks are not used (they need libhdf5 >= 1.10.7 to
//! be turned off, which Debian's 1.10.8 is): committed files are never modified in place.

mod digest;
mod error;
mod file;
mod group;
mod scales;

pub use digest::DIGEST_ATTR;
pub use error::{H5Error, Integrity};
pub use file::{FORMAT_ATTR, H5Reader, H5Writer};
pub use group::{H5Group, UNITS_SUFFIX};
