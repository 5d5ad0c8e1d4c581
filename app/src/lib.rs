//! Cairn's desktop workbench, as a library so that the `cairn` binary, the UI tests and the
//! frame benchmark all drive the same code.

pub mod record;
pub mod robot;
pub mod workbench;
