//! The result-store layout (filled in by the store issue).
