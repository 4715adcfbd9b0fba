<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-24T20:06:40.133911+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/tmp/tmpxei7jprj/custom_lengths.nod.xml"/>
        <edge-files value="/tmp/tmpxei7jprj/custom_lengths.edg.xml"/>
    </input>

    <output>
        <output-file value="/tmp/tmpxei7jprj/custom_lengths.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,250.00,0.00" origBoundary="0.00,0.00,250.00,0.00" projParameter="!"/>

    <edge id=":n1_0" function="internal">
        <lane id=":n1_0_0" index="0" speed="13.90" length="0.10" width="3.20" shape="100.00,-4.80 100.00,-4.80"/>
        <lane id=":n1_0_1" index="1" speed="13.90" length="0.10" width="3.20" shape="100.00,-1.60 100.00,-1.60"/>
    </edge>
    <edge id=":n2_0" function="internal">
        <lane id=":n2_0_0" index="0" speed="13.90" length="0.10" width="3.20" shape="150.00,-4.80 150.00,-4.80"/>
        <lane id=":n2_0_1" index="1" speed="13.90" length="0.10" width="3.20" shape="150.00,-1.60 150.00,-1.60"/>
    </edge>

    <edge id="e0" from="n0" to="n1" priority="-1" length="300.00">
        <lane id="e0_0" index="0" speed="13.90" length="300.00" width="3.20" shape="0.00,-4.80 100.00,-4.80"/>
        <lane id="e0_1" index="1" speed="13.90" length="300.00" width="3.20" shape="0.00,-1.60 100.00,-1.60"/>
    </edge>
    <edge id="e1" from="n1" to="n2" priority="-1" length="400.00">
        <lane id="e1_0" index="0" speed="13.90" length="400.00" width="3.20" shape="100.00,-4.80 150.00,-4.80"/>
        <lane id="e1_1" index="1" speed="13.90" length="400.00" width="3.20" shape="100.00,-1.60 150.00,-1.60"/>
    </edge>
    <edge id="e2" from="n2" to="n3" priority="-1" length="250.00">
        <lane id="e2_0" index="0" speed="13.90" length="250.00" width="3.20" shape="150.00,-4.80 250.00,-4.80"/>
        <lane id="e2_1" index="1" speed="13.90" length="250.00" width="3.20" shape="150.00,-1.60 250.00,-1.60"/>
    </edge>

    <junction id="n0" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-6.40"/>
    <junction id="n1" type="priority" x="100.00" y="0.00" incLanes="e0_0 e0_1" intLanes=":n1_0_0 :n1_0_1" shape="100.00,0.00 100.00,-6.40 100.00,0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="n2" type="priority" x="150.00" y="0.00" incLanes="e1_0 e1_1" intLanes=":n2_0_0 :n2_0_1" shape="150.00,0.00 150.00,-6.40 150.00,0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="n3" type="dead_end" x="250.00" y="0.00" incLanes="e2_0 e2_1" intLanes="" shape="250.00,-6.40 250.00,0.00"/>

    <connection from="e0" to="e1" fromLane="0" toLane="0" via=":n1_0_0" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="1" toLane="1" via=":n1_0_1" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="0" toLane="0" via=":n2_0_0" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="1" toLane="1" via=":n2_0_1" dir="s" state="M"/>

    <connection from=":n1_0" to="e1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
