//! The built-in simulator: the airframe plant, the emulated Crazyflie firmware, and the world that
//! flies N of them under scripted noise, faults and disturbances in lock-step simulated time.

pub mod cf;
pub mod firmware;
pub mod plant;
pub mod realtime;
pub mod run;
pub mod serve;
pub mod udp_server;
pub mod world;
