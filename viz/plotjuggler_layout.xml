<?xml version='1.0' encoding='UTF-8'?>
<!-- fst_ros: PlotJuggler 3 layout (docs/visualisation.md). The node publishes forces z up
     (REP 103: negative); the custom series "... (down +)" below are their negatives, so a
     pressing wheel or slab reads positive. Raw series stay available in the tree. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="fst_ros" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.2;0.3;0.25;0.25" count="4">
     <DockArea name="speed (m/s)">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/speed/twist/linear/x" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="contact force, compression + (N)">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="contact_force (down +)" color="#d62728"/>
       <curve name="wheelset_1/contact_force (down +)" color="#1ac938"/>
       <curve name="wheelset_2/contact_force (down +)" color="#ff7f0e"/>
       <curve name="wheelset_3/contact_force (down +)" color="#f14cc1"/>
       <curve name="wheelset_4/contact_force (down +)" color="#9467bd"/>
      </plot>
     </DockArea>
     <DockArea name="rail deflection under wheelset 1, down + (m)">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="rail_displacement (down +)" color="#17becf"/>
      </plot>
     </DockArea>
     <DockArea name="force on the invert, down + (N)">
      <plot style="Lines" mode="TimeSeries" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="invert/total_force (down +)" color="#bcbd22"/>
       <curve name="invert slab_+0 (down +)" color="#8c564b"/>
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
   <selected_topics value="/speed;/contact_force;/rail_displacement;/wheelset_1/contact_force;/wheelset_2/contact_force;/wheelset_3/contact_force;/wheelset_4/contact_force;/invert/total_force;/invert/slab_forces;/invert/slab_forces_relative;/diagnostics"/>
  </plugin>
 </Plugins>
 <previouslyLoaded_Streamer name="ROS2 Topic Subscriber"/>
 <customMathEquations>
  <snippet name="contact_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/contact_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="wheelset_1/contact_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/wheelset_1/contact_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="wheelset_2/contact_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/wheelset_2/contact_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="wheelset_3/contact_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/wheelset_3/contact_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="wheelset_4/contact_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/wheelset_4/contact_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="rail_displacement (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/rail_displacement/point/z</linked_source>
  </snippet>
  <snippet name="invert/total_force (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/invert/total_force/wrench/force/z</linked_source>
  </snippet>
  <snippet name="invert slab_+0 (down +)">
   <global></global>
   <function>return -value</function>
   <linked_source>/invert/slab_forces_relative/slab_+0/effort</linked_source>
  </snippet>
 </customMathEquations>
 <snippets/>
</root>
