# Muscle set of the pneumatic musculoskeletal arm: 27 McKibben muscles (PAMs).
# Pressures are gauge pressures in Pa (difference from atmospheric); rates in Pa/s.
# Lists are per muscle, in the order of muscle_names. Read by every node (/**) and by
# bip_ros.params.MuscleSet.load(). The robot description: a data file, the only home of
# these values (the node specs in bip_ros/params/nodes/ declare them without defaults).
/**:
  ros__parameters:
    muscle_names: [trapezius_upper, trapezius_lower, serratus_anterior, rhomboid, pectoralis_major, latissimus_dorsi, deltoid_anterior, deltoid_middle, deltoid_posterior, supraspinatus, infraspinatus, subscapularis, teres_major, coracobrachialis, biceps_long, biceps_short, triceps_long, triceps_lateral, anconeus, brachialis, brachioradialis, pronator_teres, supinator, flexor_carpi_radialis, flexor_carpi_ulnaris, extensor_carpi_radialis, extensor_carpi_ulnaris]
    min_pressure_pa: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    max_pressure_pa: [600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 400000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 600000.0, 400000.0, 600000.0, 600000.0, 400000.0, 400000.0, 400000.0, 400000.0, 400000.0, 400000.0]
    rest_pressure_pa: [150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 100000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 150000.0, 100000.0, 150000.0, 150000.0, 100000.0, 100000.0, 100000.0, 100000.0, 100000.0, 100000.0]
    max_rate_pa_per_s: [1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1500000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1500000.0, 1000000.0, 1000000.0, 1500000.0, 1500000.0, 1500000.0, 1500000.0, 1500000.0, 1500000.0]
