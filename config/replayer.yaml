# replayer (bip_ros.ros.nodes.replayer): plays a bag's /human/right_hand into the graph.
replayer:
  ros__parameters:
    bag: ''                      # bag directory; empty = the first bundled bag (bags/)
    rate: 1.0                    # playback speed; != 1 publishes /clock for use_sim_time
    restamp: true                # stamp with the send time (else time since the bag start)
    publish_tracking: true       # /human/tracking True at the start, False at the end
    publish_clock: auto          # auto | true | false
    clock_rate_hz: 100.0
    start_delay_s: 1.0
    autoplay: true               # false: wait for /replayer/start
    loop: false
    frame_id: base_link
