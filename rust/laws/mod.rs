//! Adaptive laws beyond the plain gradient: robust forms, the algebraic α estimator, the α law
//! with memory (forgetting factor), the simplex constraint, switching and tuning.

pub mod algebraic;
pub mod constraint;
pub mod forgetting;
pub mod robust;
pub mod switching;
