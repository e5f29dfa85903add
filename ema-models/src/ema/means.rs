//! The means over a split physics step (the multi-rate split, `Ema::actuate`) of what each
//! electrical step gives: what the load and the slower parts see of the fast ones.

use crate::dc_bus::DcBusOutput;
use crate::inverter::InverterLosses;
use crate::ports::{Coupling, MotorLosses, MotorOutput};

/// Sums of the electrical steps' outputs, turned into means by [`StepMeans::finish`].
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct StepMeans {
    motor: MotorOutput,
    inverter: InverterLosses,
    bus: Option<DcBusOutput>,
    coupling: Coupling,
}

impl StepMeans {
    /// Add one electrical step's motor, inverter, bus and screw coupling.
    #[inline]
    pub(super) fn add(&mut self, m: &MotorOutput, i: &InverterLosses, b: Option<DcBusOutput>, c: &Coupling) {
        let motor = &mut self.motor;
        motor.torque_n_m += m.torque_n_m;
        motor.electrical_power_w += m.electrical_power_w;
        add_losses(&mut motor.losses, &m.losses);
        motor.phase_currents_a = m.phase_currents_a;
        let inv = &mut self.inverter;
        inv.igbt_conduction_w += i.igbt_conduction_w;
        inv.diode_conduction_w += i.diode_conduction_w;
        inv.switching_w += i.switching_w;
        inv.total_w += i.total_w;
        if let Some(b) = b {
            let sum = self.bus.get_or_insert_with(DcBusOutput::default);
            sum.dc_current_a += b.dc_current_a;
            sum.inverter_power_w += b.inverter_power_w;
            sum.supply_current_a += b.supply_current_a;
            sum.supply_power_w += b.supply_power_w;
            sum.supply_loss_w += b.supply_loss_w;
            sum.chopper_power_w += b.chopper_power_w;
            sum.chopper_on |= b.chopper_on;
            sum.voltage_v = b.voltage_v;
        }
        let coupling = &mut self.coupling;
        coupling.port.force_n += c.port.force_n;
        coupling.port.rigid_mass_kg = c.port.rigid_mass_kg;
        coupling.rotor_load_torque_n_m += c.rotor_load_torque_n_m;
        coupling.loss_power_w += c.loss_power_w;
    }

    /// The means over `n` steps: torque, powers, losses, currents of the bus and forces;
    /// the phase currents and the bus voltage are the last step's, the chopper on if it was
    /// in any step.
    pub(super) fn finish(mut self, n: u32) -> (MotorOutput, InverterLosses, Option<DcBusOutput>, Coupling) {
        let w = 1.0 / f64::from(n);
        let m = &mut self.motor;
        m.torque_n_m *= w;
        m.electrical_power_w *= w;
        let l = &mut m.losses;
        let i = &mut self.inverter;
        let c = &mut self.coupling;
        for x in [
            &mut l.copper_w,
            &mut l.core_w,
            &mut l.friction_w,
            &mut l.magnet_w,
            &mut l.fault_w,
            &mut l.total_w,
            &mut i.igbt_conduction_w,
            &mut i.diode_conduction_w,
            &mut i.switching_w,
            &mut i.total_w,
            &mut c.port.force_n,
            &mut c.rotor_load_torque_n_m,
            &mut c.loss_power_w,
        ] {
            *x *= w;
        }
        if let Some(b) = &mut self.bus {
            for x in [
                &mut b.dc_current_a,
                &mut b.inverter_power_w,
                &mut b.supply_current_a,
                &mut b.supply_power_w,
                &mut b.supply_loss_w,
                &mut b.chopper_power_w,
            ] {
                *x *= w;
            }
        }
        (self.motor, self.inverter, self.bus, self.coupling)
    }
}

/// `sum += part`, each loss.
fn add_losses(sum: &mut MotorLosses, part: &MotorLosses) {
    sum.copper_w += part.copper_w;
    sum.core_w += part.core_w;
    sum.friction_w += part.friction_w;
    sum.magnet_w += part.magnet_w;
    sum.fault_w += part.fault_w;
    sum.total_w += part.total_w;
}
