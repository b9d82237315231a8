//! The integration tests, one binary (one link) with a module per source
//! area: `cargo test --test it MODULE::` runs one area, e.g.
//! `cargo test --release --test it landing::`.

mod common;

mod cli;
mod cli_contact;
mod complementarity;
mod constrained;
mod constrained_solve;
mod controller;
mod drops;
mod experiment;
mod figures;
mod generated;
mod goals;
mod impact;
mod in_joint;
mod landing;
mod layers;
mod lower_falls;
mod models;
mod pendulum2;
mod posture_scan;
mod prelanding;
mod scenario;
mod search;
mod semiflat;
mod servo;
mod simulate;
mod stance;
mod surface;
mod sweep;
