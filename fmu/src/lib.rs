//! The bench's models as FMI 3.0 Co-Simulation FMUs (docs/fmu.md): one library serves the
//! stand FMU (`tvc_stand`: two EMAs on the rigid test stand) and the vehicle FMU
//! (`tvc_vehicle`: two EMAs on the flying vehicle), told apart by the instantiation token.
//! The model is the bench itself, built from a tvc-hil configuration by `bench::build` and
//! stepped by `hil_core::BenchSystem::update`: no copy of the physics.

pub mod abi;
pub mod description;
pub mod model;
pub mod package;
pub mod variables;
