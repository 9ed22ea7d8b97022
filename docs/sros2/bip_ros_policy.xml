<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access-control policy of the bip_ros graph (docs/sros2/README.md).
     One enclave per node; each may publish / subscribe / serve only what it needs.
     Operator tools (ros2 lifecycle, bip-ros operator) get their own enclave below. -->
<policy version="0.2.0">
  <enclaves>
    <!-- pam_driver: the only node that commands valves; follows the smoother only -->
    <enclave path="/bip_ros/pam_driver">
      <profiles>
        <profile ns="/" node="pam_driver">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/pam/state</topic>
            <topic>/pam/valve_command</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/pam/reference</topic>
            <topic>/pam/sensor</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/estop</service>
            <service>~/reset_estop</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- smoother: the only publisher of /pam/reference -->
    <enclave path="/bip_ros/smoother">
      <profiles>
        <profile ns="/" node="smoother">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/pam/reference</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/bip/trajectory</topic>
            <topic>/bip/active</topic>
            <topic>/human/tracking</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- bip_node: the only publisher of /bip/trajectory -->
    <enclave path="/bip_ros/bip_node">
      <profiles>
        <profile ns="/" node="bip_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/bip/trajectory</topic>
            <topic>/bip/phase</topic>
            <topic>/bip/active</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/human/right_hand</topic>
            <topic>/human/tracking</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/start</service>
            <service>~/reset</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- tracker_bridge: input topic: as configured (input/topic parameters) -->
    <enclave path="/bip_ros/tracker_bridge">
      <profiles>
        <profile ns="/" node="tracker_bridge">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/human/right_hand</topic>
            <topic>/human/tracking</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/tracker/point</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- sim_plant: simulation only: not on the robot PC -->
    <enclave path="/bip_ros/sim_plant">
      <profiles>
        <profile ns="/" node="sim_plant">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/pam/sensor</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/pam/valve_command</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- sim_partner: simulation only -->
    <enclave path="/bip_ros/sim_partner">
      <profiles>
        <profile ns="/" node="sim_partner">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/human/right_hand</topic>
            <topic>/human/tracking</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/pam/state</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/restart</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- replayer: simulation / replay only -->
    <enclave path="/bip_ros/replayer">
      <profiles>
        <profile ns="/" node="replayer">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
            <topic>/human/right_hand</topic>
            <topic>/human/tracking</topic>
            <topic>/clock</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/start</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- recorder: records only: subscribes, never publishes -->
    <enclave path="/bip_ros/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/human/right_hand</topic>
            <topic>/pam/reference</topic>
            <topic>/pam/state</topic>
            <topic>/human/tracking</topic>
            <topic>/bip/trajectory</topic>
            <topic>/bip/phase</topic>
            <topic>/bip/active</topic>
            <topic>/pam/valve_command</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/start</service>
            <service>~/stop</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the operator console on the robot PC: e-stop, lifecycle, parameters -->
    <enclave path="/bip_ros/operator">
      <profiles>
        <profile ns="/" node="bip_ros_operator">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services request="ALLOW">
            <service>/pam_driver/change_state</service>
            <service>/pam_driver/get_state</service>
            <service>/pam_driver/get_available_states</service>
            <service>/pam_driver/get_available_transitions</service>
            <service>/pam_driver/get_transition_graph</service>
            <service>/pam_driver/set_parameters</service>
            <service>/pam_driver/get_parameters</service>
            <service>/bip_node/change_state</service>
            <service>/bip_node/get_state</service>
            <service>/bip_node/get_available_states</service>
            <service>/bip_node/get_available_transitions</service>
            <service>/bip_node/get_transition_graph</service>
            <service>/bip_node/set_parameters</service>
            <service>/bip_node/get_parameters</service>
            <service>/pam_driver/estop</service>
            <service>/pam_driver/reset_estop</service>
            <service>/bip_node/start</service>
            <service>/bip_node/reset</service>
            <service>/recorder/start</service>
            <service>/recorder/stop</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
