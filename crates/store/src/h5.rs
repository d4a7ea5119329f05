//! HDF5 files (filled in by the store issue).
