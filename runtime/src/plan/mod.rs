//! Planning before the run: the pre-landing posture and joint speeds at the
//! contact instant (paper Eq. 7).

pub mod prelanding;
pub mod search;
