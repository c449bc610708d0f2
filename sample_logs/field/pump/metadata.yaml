rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 120000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 60005
  topics_with_message_count: []
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - pump_0.mcap
  files:
    - path: pump_0.mcap
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 120000000000
      message_count: 60005
