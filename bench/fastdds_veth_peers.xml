<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for bench/bench_distributed.py (issue 6, part 4): the two network namespaces
  joined by a veth pair, 10.56.0.1 (arm_sim, servo_node, monitor) and 10.56.0.2 (dynamics_node).

  - UDPv4 only (no shared-memory transport): both namespaces share /dev/shm and the host
    name, so Fast DDS would otherwise treat them as one host and move the samples through
    shared memory, never over the veth.
  - Static initial peers: discovery announcements go by unicast to both addresses, so it does
    not depend on multicast on the veth (which needs a multicast route in each namespace).
    maxInitialPeersRange = 8 covers up to 8 participants per address (participant ids 0..7:
    arm_sim, servo_node, the monitor and send_goal use four in the first namespace).

  Use: FASTRTPS_DEFAULT_PROFILES_FILE=bench/fastdds_veth_peers.xml (and FASTDDS_DEFAULT_PROFILES_FILE,
  the Fast DDS 3 name), ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (not LOCALHOST).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>puma560_veth_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>8</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="puma560_veth" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>puma560_veth_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>10.56.0.1</address>
            </udpv4>
          </locator>
          <locator>
            <udpv4>
              <address>10.56.0.2</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
