<?xml version='1.0' encoding='UTF-8'?>
<!-- orni_aero: the outputs of aero_node, from a bag (File > Load Data) or live
     (ROS2 Topic Subscriber), then File > Load Layout. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="orni_aero" containers="1">
   <Container>
    <DockSplitter orientation="-" sizes="0.25;0.25;0.25;0.25" count="4">
     <DockArea name="cycle-mean force, body z [N]: modelled and measured">
      <plot mode="TimeSeries" style="Lines">
       <curve name="/aero/wrench_mean/wrench/force/z" color="#d62728"/>
       <curve name="/aero/measured_wrench_mean/wrench/force/z" color="#1f1f1f"/>
       <curve name="/aero/wind_wrench_mean/wrench/force/z" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="thrust and body x force [N]">
      <plot mode="TimeSeries" style="Lines">
       <curve name="/aero/wind_wrench_mean/wrench/force/x" color="#1f77b4"/>
       <curve name="/aero/wrench_mean/wrench/force/x" color="#d62728"/>
       <curve name="/aero/measured_wrench_mean/wrench/force/x" color="#1f1f1f"/>
      </plot>
     </DockArea>
     <DockArea name="mechanical power [W]">
      <plot mode="TimeSeries" style="Lines">
       <curve name="/aero/power/data" color="#9ecae1"/>
       <curve name="/aero/power_mean/data" color="#08519c"/>
      </plot>
     </DockArea>
     <DockArea name="stall share and flap frequency [Hz]">
      <plot mode="TimeSeries" style="Lines">
       <curve name="/aero/stall_fraction/data" color="#d62728"/>
       <curve name="/aero/flap_frequency/data" color="#2ca02c"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <previouslyLoaded_Datafiles/>
 <customMathEquations/>
 <snippets/>
</root>
