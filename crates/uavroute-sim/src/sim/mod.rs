//! The simulation: the flight model (paper eq. 3), the maneuver library (Table I as
//! corrected), the observation encodings (eq. 4–5), the scenarios (SPEC §10, §12,
//! §13: approach, wind, roll dynamics, routes and no-fly zones), the walls one
//! decision ahead, the task (reward eq. 8–9, termination) and the vectorised env
//! batch (SPEC §7).

pub mod angles;
pub mod batch;
pub mod dubins;
pub mod flight;
pub mod maneuvers;
pub mod mission;
pub mod observation;
pub mod roll;
pub mod rolling_walls;
pub mod scenario;
pub mod task;
pub mod walls;
pub mod zone_paths;
