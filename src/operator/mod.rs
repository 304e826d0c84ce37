//! The operator side of the live daemon (placeholder; filled in below).
