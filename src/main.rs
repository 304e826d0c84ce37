//! The flockd command line: parses arguments, sets up tracing, and hands off to the library.
fn main() {}
