//! softcatch-shm: the messages that cross process boundaries (wrench samples, object
//! observations, release triggers, controller logs) and, behind the `ipc` feature, their
//! iceoryx2 shared-memory channels.
//!
//! The message types and channels arrive with the shared-memory issue; this crate exists now so
//! that the workspace layout is final and later work only adds to it.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
