<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-24T20:06:39.956198+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/tmp/tmpxei7jprj/wide_junction.nod.xml"/>
        <edge-files value="/tmp/tmpxei7jprj/wide_junction.edg.xml"/>
    </input>

    <output>
        <output-file value="/tmp/tmpxei7jprj/wide_junction.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,380.00,150.00" origBoundary="0.00,-12.00,380.00,150.00" projParameter="!"/>

    <edge id=":j_0" function="internal">
        <lane id=":j_0_0" index="0" speed="13.90" length="56.13" width="3.20" shape="170.00,-4.80 181.90,-2.96 198.96,1.52 215.70,7.03 226.65,12.00"/>
        <lane id=":j_0_1" index="1" speed="13.90" length="56.13" width="3.20" shape="170.00,-1.60 181.00,-0.26 196.07,3.12 210.83,7.53 220.88,12.00"/>
    </edge>
    <edge id=":j_2" function="internal">
        <lane id=":j_2_0" index="0" speed="12.74" length="37.61" width="3.20" shape="170.00,-1.60 183.82,-0.75 193.70,1.80 199.62,6.05 201.60,12.00"/>
    </edge>

    <edge id="a" from="s" to="j" priority="2">
        <lane id="a_0" index="0" speed="13.90" length="170.00" width="3.20" shape="0.00,-4.80 170.00,-4.80"/>
        <lane id="a_1" index="1" speed="13.90" length="170.00" width="3.20" shape="0.00,-1.60 170.00,-1.60"/>
    </edge>
    <edge id="b" from="j" to="t" priority="2">
        <lane id="b_0" index="0" speed="13.90" length="189.90" width="3.20" shape="226.65,12.00 382.66,116.01"/>
        <lane id="b_1" index="1" speed="13.90" length="189.90" width="3.20" shape="220.88,12.00 380.89,118.67"/>
    </edge>
    <edge id="l" from="j" to="nl" priority="1">
        <lane id="l_0" index="0" speed="13.90" length="138.00" width="3.20" shape="201.60,12.00 201.60,150.00"/>
    </edge>

    <junction id="j" type="priority" x="200.00" y="0.00" incLanes="a_0 a_1" intLanes=":j_0_0 :j_0_1 :j_2_0" shape="170.00,-12.00 230.00,-12.00 230.00,12.00 170.00,12.00" customShape="1">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="nl" type="dead_end" x="200.00" y="150.00" incLanes="l_0" intLanes="" shape="203.20,150.00 200.00,150.00"/>
    <junction id="s" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-6.40"/>
    <junction id="t" type="dead_end" x="380.00" y="120.00" incLanes="b_0 b_1" intLanes="" shape="383.55,114.67 380.00,120.00"/>

    <connection from="a" to="b" fromLane="0" toLane="0" via=":j_0_0" dir="s" state="M"/>
    <connection from="a" to="b" fromLane="1" toLane="1" via=":j_0_1" dir="s" state="M"/>
    <connection from="a" to="l" fromLane="1" toLane="0" via=":j_2_0" dir="l" state="M"/>

    <connection from=":j_0" to="b" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":j_0" to="b" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":j_2" to="l" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
