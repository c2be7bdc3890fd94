<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler 3 layout for the topics of sma_laguerre_control (docs/nodes.md, "Topics
     and QoS"). Untested against a real PlotJuggler. Tabs: rig A (joint wire), the
     Laguerre weights (data[0] is the sample time, data[1..N] the weights), rig B
     (joint slider, the split's wire voltages), self-sensing (rig A, optional).
     Curves of a tab whose topics a run lacks are offered as empty placeholders. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="rig A" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="displacement (m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/joint_states/wire/position" color="#1f77b4"/>
       <curve name="/reference_stamped/reference/position" color="#ff7f0e"/>
       <curve name="/reference/data" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="voltage (V)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/voltage_command/data" color="#2ca02c"/>
       <curve name="/joint_states/wire/effort" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="weights" containers="1">
   <Container>
    <DockSplitter orientation="-" count="1" sizes="1.000000">
     <DockArea name="laguerre_weights c_0 .. c_4">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/laguerre_weights/data[1]" color="#1f77b4"/>
       <curve name="/laguerre_weights/data[2]" color="#ff7f0e"/>
       <curve name="/laguerre_weights/data[3]" color="#2ca02c"/>
       <curve name="/laguerre_weights/data[4]" color="#d62728"/>
       <curve name="/laguerre_weights/data[5]" color="#9467bd"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="rig B" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="displacement (m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/joint_states/slider/position" color="#1f77b4"/>
       <curve name="/reference_stamped/reference/position" color="#ff7f0e"/>
       <curve name="/reference/data" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="voltage (V)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/voltage_command/data" color="#2ca02c"/>
       <curve name="/voltage_left/data" color="#9467bd"/>
       <curve name="/voltage_right/data" color="#8c564b"/>
       <curve name="/joint_states/slider/effort" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab tab_name="self-sensing" containers="1">
   <Container>
    <DockSplitter orientation="-" count="2" sizes="0.500000;0.500000">
     <DockArea name="displacement (m)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/joint_states/wire/position" color="#1f77b4"/>
       <curve name="/self_sensing/wire/position" color="#17becf"/>
      </plot>
     </DockArea>
     <DockArea name="wire resistance (ohm)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="10.000000" bottom="0.000000" top="1.000000"/>
       <limitY/>
       <curve name="/self_sensing/wire/effort" color="#e377c2"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="false"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/joint_states;/reference;/reference_stamped;/voltage_command;/laguerre_weights;/voltage_left;/voltage_right;/self_sensing"/>
  </plugin>
 </Plugins>
 <previouslyLoaded_Streamer name="ROS2 Topic Subscriber"/>
</root>
