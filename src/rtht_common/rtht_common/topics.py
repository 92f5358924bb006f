"""Relative topic names of the hybrid-test graph (namespace with ``-r __ns:=/rig1``)."""

DISPLACEMENT_DEMAND = 'displacement_demand'
ACTUATOR_COMMAND = 'actuator_command'
PHYSICAL_FEEDBACK = 'physical_feedback'
NUMERICAL_STATE = 'numerical_state'
PASSIVITY_DAMPING = 'passivity_damping'
ENERGY = 'energy'
TEST_STATUS = 'test_status'
TIMING = 'timing'
LINK_EVENTS = 'link_events'

#: Topics carrying one message per loop step, with their message type name.
LOOP_TOPICS: dict[str, str] = {
    DISPLACEMENT_DEMAND: 'rtht_msgs/msg/DisplacementDemand',
    ACTUATOR_COMMAND: 'rtht_msgs/msg/ActuatorCommand',
    PHYSICAL_FEEDBACK: 'rtht_msgs/msg/PhysicalFeedback',
    NUMERICAL_STATE: 'rtht_msgs/msg/NumericalState',
    PASSIVITY_DAMPING: 'rtht_msgs/msg/PassivityDamping',
    ENERGY: 'rtht_msgs/msg/Energy',
}
STATUS_TYPE = 'rtht_msgs/msg/TestStatus'
TIMING_TYPE = 'rtht_msgs/msg/Timing'
LINK_EVENT_TYPE = 'rtht_msgs/msg/LinkEvent'
#: Every topic a process may write into its part of the test's bag, with its message type name: the loop topics
#: and the link's ``link_events`` (two a period, made by the link: recorded where they are made too).
RECORDED_TOPICS: dict[str, str] = {**LOOP_TOPICS, LINK_EVENTS: LINK_EVENT_TYPE}

#: Fields of each loop topic's message that the loop computes (SI units), in record order.
FIELDS: dict[str, tuple[str, ...]] = {
    DISPLACEMENT_DEMAND: ('x', 'v'),
    ACTUATOR_COMMAND: ('x', 'force_feedforward'),
    PHYSICAL_FEEDBACK: ('x', 'f'),
    NUMERICAL_STATE: ('x', 'v', 'excitation', 'interface_force', 'damper_force', 'damper_rate'),
    PASSIVITY_DAMPING: ('damper_rate',),
    ENERGY: ('e_physical', 'e_numerical', 'delta_e', 'damper_rate', 'damper_force', 'gain', 'carried_energy'),
}
