//! The robot link's domain, shared by both ends: the approved-plan envelope (hashes and checks)
//! and the reference executor that runs approved plans in the physics twin. HTTP lives in the
//! app crate; nothing here knows about it.

pub mod envelope;
pub mod executor;
