//! Plant simulator library.
