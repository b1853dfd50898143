//! The simulation, free of torch: the flight model (paper eq. 3), the maneuver
//! library (Table I as corrected), the observation encodings (eq. 4–5) and the
//! vectorised route-guidance environment (reward eq. 8–9, termination).

pub mod dubins;
pub mod env;
pub mod flight;
pub mod maneuvers;
pub mod observation;
pub mod scenario;
