# Placeholder ROS 2 parameter file for the puma560_control nodes.
# Installed to share/puma560_control/config/puma560.yaml.
# Node parameters (e.g. arm_sim, dynamics_node, servo_node) will be added here, in the
# usual form:
#   <node_name>:
#     ros__parameters:
#       <name>: <value>
{}
