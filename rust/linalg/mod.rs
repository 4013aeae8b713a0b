//! Small linear algebra of companion-form systems: companion products, Routh–Hurwitz, Lyapunov, SVD.

pub mod companion;
pub mod svd;
