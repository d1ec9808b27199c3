//! Shared helpers of softcatch's integration tests.
//!
//! - [`alloc`]: a counting global allocator and [`alloc::assert_no_alloc`], the zero-allocation
//!   check every real-time entry point is held to.
//! - [`random`]: seeded generators of robot-like test data.
//! - [`qp_cases`]: instances of the velocity-matching QP for cross-checks.
//! - [`sim`]: pieces of closed-loop runs on the fixture.
//! - [`fuzz_parsers`]: seeded fuzzing of the host's parsers (the test and `fuzz-parsers`).
//! - [`fuzz_step`]: seeded fuzzing of `Catcher::step` (the property test and `fuzz-step`).
#![deny(missing_docs)]

pub mod alloc;
pub mod fuzz_parsers;
pub mod fuzz_step;
pub mod qp_cases;
pub mod random;
pub mod sim;
