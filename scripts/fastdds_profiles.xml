<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profiles of the dock suite (scripts/env.sh exports FASTRTPS_DEFAULT_PROFILES_FILE
  pointing here unless it is already set).

  "service": the response writer of every ROS 2 service server. rmw_fastrtps sends a
  response only once the server has matched the client's response reader, and waits for
  that match at most this writer's max_blocking_time (Fast DDS default 100 ms); then it
  drops the response (rclpy prints only "RuntimeWarning: failed to send response
  (timeout): client will not receive response") and the client waits for ever. A client's
  wait_for_service sees only its own side of the match, so a first call right after it,
  answered quickly, loses its response whenever the server discovers the client's
  response reader more than 100 ms after its request writer (a busy machine, a lost
  discovery packet). 5 s covers a discovery repair on a loaded machine; the wait ends as
  soon as the reader matches, and a client that is gone is not waited for.
  tests/graph/test_service_response_wait.py checks that this profile is in effect.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="service">
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
          <max_blocking_time>
            <sec>5</sec>
            <nanosec>0</nanosec>
          </max_blocking_time>
        </reliability>
      </qos>
    </data_writer>
  </profiles>
</dds>
