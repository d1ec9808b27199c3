//! softcatch-host: the std side of softcatch. The `softcatch` binary is a thin CLI over it.
//!
//! - [`learn`]: the offline learning chain from human demonstrations to a model file.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod learn;
