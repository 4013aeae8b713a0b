//! Small linear algebra of companion-form systems: companion products, Routh–Hurwitz, Lyapunov,
//! SVD, and polynomial arithmetic for transfer functions.

pub mod companion;
pub mod poly;
pub mod svd;
