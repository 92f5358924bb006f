"""rtht_common.rosidl_light: message type support without rosidl's code generator, and the generator on demand."""

from __future__ import annotations

import subprocess
import sys

PROGRAM = '''
import sys
import rtht_common  # installs the light rosidl_generator_py
import rclpy
from rtht_msgs.msg import Energy
from std_srvs.srv import Trigger

rclpy.init()
node = rclpy.create_node('rosidl_light_probe')
node.create_publisher(Energy, 'energy', 10)
node.create_service(Trigger, 'trigger', lambda request, response: response)
heavy = sorted(name for name in ('lark', 'em', 'rosidl_parser.parser', 'rosidl_generator_py.generate_py_impl')
               if name in sys.modules)
print('heavy:', heavy)
import rosidl_generator_py
print('generate_py:', callable(rosidl_generator_py.generate_py))
node.destroy_node()
rclpy.shutdown()
'''


def test_a_node_with_a_publisher_and_a_service_loads_no_code_generator_until_one_is_asked_for() -> None:
    done = subprocess.run([sys.executable, '-c', PROGRAM], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'heavy: []' in done.stdout, done.stdout  # upstream's package imports lark, empy and the IDL parser
    assert 'generate_py: True' in done.stdout, done.stdout
