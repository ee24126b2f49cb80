//! llpm-deploy: the robot-car runtime that runs a trained policy on a vehicle.
//! Vehicle backends, live policy swap, a watchdog, telemetry and MCAP logging.
//! Depends on llpm-nn, llpm-sim and llpm-transport only.
