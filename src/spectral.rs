//! STUB — spectral radius (issue 2).
