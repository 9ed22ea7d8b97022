# Simulated valve + McKibben muscle dynamics (bip_ros.sim.plant.PamPlant), one set for all
# muscles. Pressures are gauge Pa, times s. These are sim_plant parameters: the defaults live
# in bip_ros/params/nodes/sim_plant.py and this file must equal them; it stays a separate
# file to keep the plant model together with its sources.
#
# Valve command semantics: the command is the supply-side pressure the proportional valve
# tries to establish in the muscle (Pa); the muscle pressure follows it through dead time,
# hysteresis, a pressure-dependent first-order lag and a flow (slew) limit.
#
# Sources for the orders of magnitude (no single robot was identified; values are typical):
# - Chou & Hannaford 1996, "Measurement and modeling of McKibben pneumatic artificial
#   muscles", IEEE Trans. Robot. Autom. 12(1): static force/pressure hysteresis of a few
#   percent, pressure dynamics of a closed volume filled through an orifice.
# - Tondu & Lopez 2000, "Modeling and control of McKibben artificial muscle robot actuators",
#   IEEE Control Systems 20(2): first-order pressure dynamics with time constants of tens to
#   ~150 ms that grow with pressure/volume.
# - Festo MPYE proportional directional valve datasheet: switching/response time of a few ms
#   plus tubing transport delay; with several metres of tubing the total dead time in
#   musculoskeletal robots is 20-40 ms. Choked (sonic) flow bounds the pressure rate.
sim_plant:
  ros__parameters:
    rate_hz: 500.0
    dead_time_s: 0.03            # valve + tubing transport delay
    tau_pressure_pa: [100000.0, 600000.0]   # lag time constant breakpoints (interpolated,
    tau_s: [0.045, 0.13]                    # held constant outside the range)
    max_fill_rate_pa_per_s: 4000000.0       # choked inflow limit
    max_exhaust_rate_pa_per_s: 3000000.0    # choked outflow limit
    hysteresis_pa: 2000.0        # half-width of the play (backlash) operator
    sensor_noise_std_pa: 800.0   # pressure sensor noise (Gaussian)
    supply_pressure_pa: 700000.0 # upper hard limit of the muscle pressure (true value)
    seed: 0
