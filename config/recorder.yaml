# recorder (bip_ros.ros.nodes.recorder): one rosbag2 (MCAP) bag per demonstration, started and
# stopped by /recorder/start and /recorder/stop (std_srvs/Trigger). Raw CDR subscriptions;
# small chunks, flushed as each closes, so a crash loses at most the last chunk.
recorder:
  ros__parameters:
    out_dir: recordings          # bags go into <out_dir>/<prefix>_NNN
    prefix: demo
    topics: [human/right_hand, pam/reference, pam/state]   # relative: the node namespace
    types: ['']                  # [''] = the known types of these topics
    chunk_size: 16384            # bytes
    # custom_data of the next bag (settable at run time, e.g. between demonstrations)
    participant: ''
    trajectory_id: ''
    repetition: ''
    speed: ''
