//! The robot link: the HTTP API in front of the reference executor, and the client with its
//! outbox that the command line and the workbench send approved plans through.

pub mod client;
pub mod server;
