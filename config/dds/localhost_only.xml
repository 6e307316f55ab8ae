<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of fsw_cell: the ROS graph accepts participants of this host only.

  Applied by default to every process of the venv and every installed node (the environment
  variables FASTRTPS_DEFAULT_PROFILES_FILE and FASTDDS_DEFAULT_PROFILES_FILE name this file
  unless one of them is set already); FSW_CELL_ROS_NETWORK=1 leaves it out, for a graph on your
  network. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST only limits whom a participant announces
  itself to: without this profile its UDP sockets listen on every address of the machine and a
  participant elsewhere that names this host in ROS_STATIC_PEERS joins the graph.

  The one UDPv4 transport here is bound to 127.0.0.1: every socket a participant receives on is
  on loopback, so nothing from another machine reaches it. Under the LOCALHOST discovery range
  rmw_fastrtps (Jazzy) appends its own shared-memory transport (the data path between processes
  of this host) and a UDPv4 transport of its own after this one: the latter finds the
  participant's ports taken on loopback by this transport, so it receives nothing; it only
  opens its send sockets (an ephemeral port on 0.0.0.0 and on each interface, which nothing
  reads).

  maxInitialPeersRange: participants of this host are found by unicast to 127.0.0.1 on the
  ports of participant ids 0..31 (rmw_fastrtps's own LOCALHOST value; the live graph is about
  ten processes).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>fsw_cell_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaces>
        <allowlist>
          <interface name="127.0.0.1"/>
        </allowlist>
      </interfaces>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="fsw_cell_localhost_only" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>fsw_cell_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
