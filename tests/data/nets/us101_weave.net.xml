<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2022-08-21 21:24:48 by Eclipse SUMO netedit Version 1.10.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <sumo-net-file value="scenarios/NGSIM/us101/map.net.xml"/>
    </input>

    <output>
        <output-file value="scenarios/NGSIM/us101/map.net.xml"/>
    </output>

    <processing>
        <geometry.min-radius.fix.railways value="false"/>
        <geometry.max-grade.fix value="false"/>
        <offset.disable-normalization value="true"/>
        <lefthand value="false"/>
    </processing>

    <junctions>
        <no-internal-links value="false"/>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="5"/>
        <junctions.limit-turn-speed value="5.5"/>
        <rectangular-lane-cut value="false"/>
    </junctions>

    <pedestrian>
        <walkingareas value="false"/>
    </pedestrian>

    <report>
        <aggregate-warnings value="5"/>
    </report>

</configuration>
-->

<net version="1.9" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="-17.37,-3.00" convBoundary="-0.57,-0.26,26.86,674.49" origBoundary="-10000000000.00,-10000000000.00,10000000000.00,10000000000.00" projParameter="!"/>

    <edge id=":gneJ0_0" function="internal">
        <lane id=":gneJ0_0_0" index="0" speed="13.89" length="3.19" width="3.70" shape="20.09,160.16 20.00,161.10 19.93,161.75 19.90,162.40 19.90,163.34"/>
    </edge>
    <edge id=":gneJ0_1" function="internal">
        <lane id=":gneJ0_1_0" index="0" speed="13.89" length="3.25" width="3.70" shape="16.36,160.16 16.20,163.36"/>
        <lane id=":gneJ0_1_1" index="1" speed="13.89" length="3.25" width="3.70" shape="12.66,160.15 12.50,163.38"/>
        <lane id=":gneJ0_1_2" index="2" speed="13.89" length="3.25" width="3.70" shape="8.96,160.15 8.80,163.40"/>
        <lane id=":gneJ0_1_3" index="3" speed="13.89" length="3.25" width="3.70" shape="5.26,160.15 5.10,163.42"/>
        <lane id=":gneJ0_1_4" index="4" speed="13.89" length="3.25" width="3.70" shape="1.56,160.14 1.40,163.44"/>
    </edge>
    <edge id=":gneJ1_0" function="internal">
        <lane id=":gneJ1_0_0" index="0" speed="13.89" length="3.48" width="4.50" shape="21.09,405.31 21.11,408.80"/>
    </edge>
    <edge id=":gneJ1_1" function="internal">
        <lane id=":gneJ1_1_0" index="0" speed="13.89" length="3.73" width="3.70" shape="17.39,405.33 17.51,408.90"/>
        <lane id=":gneJ1_1_1" index="1" speed="13.89" length="3.73" width="3.70" shape="13.69,405.35 13.81,409.00"/>
        <lane id=":gneJ1_1_2" index="2" speed="13.89" length="3.73" width="3.70" shape="9.99,405.37 10.11,409.10"/>
        <lane id=":gneJ1_1_3" index="3" speed="13.89" length="3.73" width="3.70" shape="6.29,405.39 6.41,409.17"/>
        <lane id=":gneJ1_1_4" index="4" speed="13.89" length="3.73" width="3.70" shape="2.59,405.41 2.71,409.30"/>
    </edge>

    <edge id="E2" from="J7" to="gneJ0" priority="-1" shape="26.86,132.24 22.39,140.69 20.01,146.57 18.98,152.69 18.29,159.61">
        <lane id="E2_0" index="0" speed="13.89" length="28.71" width="3.70" shape="28.50,133.11 24.07,141.47 21.80,147.08 20.81,152.94 20.09,160.16"/>
    </edge>
    <edge id="E4" from="gneJ1" to="J11" priority="-1" shape="18.86,408.86 21.29,497.81">
        <lane id="E4_0" index="0" speed="13.89" length="88.98" width="4.50" shape="21.11,408.80 23.54,497.75"/>
    </edge>
    <edge id="gneE0" from="gneJ0" to="gneJ1" priority="-1" spreadType="center" shape="10.65,163.39 11.84,405.36">
        <lane id="gneE0_0" index="0" speed="13.89" length="241.97" width="3.70" shape="19.90,163.34 21.09,405.31"/>
        <lane id="gneE0_1" index="1" speed="13.89" length="241.97" width="3.70" shape="16.20,163.36 17.39,405.33"/>
        <lane id="gneE0_2" index="2" speed="13.89" length="241.97" width="3.70" shape="12.50,163.38 13.69,405.35"/>
        <lane id="gneE0_3" index="3" speed="13.89" length="241.97" width="3.70" shape="8.80,163.40 9.99,405.37"/>
        <lane id="gneE0_4" index="4" speed="13.89" length="241.97" width="3.70" shape="5.10,163.42 6.29,405.39"/>
        <lane id="gneE0_5" index="5" speed="13.89" length="241.97" width="3.70" shape="1.40,163.44 2.59,405.41"/>
    </edge>
    <edge id="gneE3" from="J1" to="gneJ0" priority="-1" shape="-0.13,0.74 -0.29,160.14">
        <lane id="gneE3_0" index="0" speed="13.89" length="160.15" width="3.70" shape="16.52,-0.00 16.36,160.16"/>
        <lane id="gneE3_1" index="1" speed="13.89" length="160.15" width="3.70" shape="12.82,-0.00 12.66,160.15"/>
        <lane id="gneE3_2" index="2" speed="13.89" length="160.15" width="3.70" shape="9.12,-0.00 8.96,160.15"/>
        <lane id="gneE3_3" index="3" speed="13.89" length="160.15" width="3.70" shape="5.42,-0.00 5.26,160.15"/>
        <lane id="gneE3_4" index="4" speed="13.89" length="160.15" width="3.70" shape="1.72,0.00 1.56,160.14"/>
    </edge>
    <edge id="gneE4" from="gneJ1" to="gneJ2" priority="-1" shape="0.86,409.14 -0.57,674.49">
        <lane id="gneE4_0" index="0" speed="13.89" length="265.45" width="3.70" shape="17.51,408.90 16.08,674.58"/>
        <lane id="gneE4_1" index="1" speed="13.89" length="265.45" width="3.70" shape="13.81,409.00 12.38,674.56"/>
        <lane id="gneE4_2" index="2" speed="13.89" length="265.45" width="3.70" shape="10.11,409.10 8.68,674.54"/>
        <lane id="gneE4_3" index="3" speed="13.89" length="265.45" width="3.70" shape="6.41,409.17 4.98,674.52"/>
        <lane id="gneE4_4" index="4" speed="13.89" length="265.45" width="3.70" shape="2.71,409.30 1.28,674.50"/>
    </edge>

    <junction id="J1" type="dead_end" x="15.95" y="-0.26" incLanes="" intLanes="" shape="0.00,0.00 18.13,0.00" customShape="1"/>
    <junction id="J11" type="dead_end" x="21.29" y="497.81" incLanes="E4_0" intLanes="" shape="25.79,497.69 21.29,497.81"/>
    <junction id="J7" type="dead_end" x="26.86" y="132.24" incLanes="" intLanes="" shape="26.86,132.24 30.13,133.97" fringe="inner"/>
    <junction id="gneJ0" type="priority" x="17.13" y="160.37" incLanes="E2_0 gneE3_0 gneE3_1 gneE3_2 gneE3_3 gneE3_4" intLanes=":gneJ0_0_0 :gneJ0_1_0 :gneJ0_1_1 :gneJ0_1_2 :gneJ0_1_3 :gneJ0_1_4" shape="-0.45,163.44 21.75,163.34 21.76,162.16 21.79,161.75 21.83,161.33 21.88,160.84 21.95,160.16 -0.29,160.14">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="gneJ1" type="priority" x="18.38" y="409.62" incLanes="gneE0_0 gneE0_1 gneE0_2 gneE0_3 gneE0_4 gneE0_5" intLanes=":gneJ1_0_0 :gneJ1_1_0 :gneJ1_1_1 :gneJ1_1_2 :gneJ1_1_3 :gneJ1_1_4" shape="0.86,409.35 23.36,408.74 23.23,407.46 23.13,407.02 23.04,406.58 22.97,406.04 22.94,405.31 0.74,405.41">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="gneJ2" type="dead_end" x="-0.57" y="674.49" incLanes="gneE4_0 gneE4_1 gneE4_2 gneE4_3 gneE4_4" intLanes="" shape="17.93,674.59 -0.57,674.49"/>

    <connection from="E2" to="gneE0" fromLane="0" toLane="0" via=":gneJ0_0_0" dir="s" state="M"/>
    <connection from="gneE0" to="E4" fromLane="0" toLane="0" via=":gneJ1_0_0" dir="s" state="M"/>
    <connection from="gneE0" to="gneE4" fromLane="1" toLane="0" via=":gneJ1_1_0" dir="s" state="M"/>
    <connection from="gneE0" to="gneE4" fromLane="2" toLane="1" via=":gneJ1_1_1" dir="s" state="M"/>
    <connection from="gneE0" to="gneE4" fromLane="3" toLane="2" via=":gneJ1_1_2" dir="s" state="M"/>
    <connection from="gneE0" to="gneE4" fromLane="4" toLane="3" via=":gneJ1_1_3" dir="s" state="M"/>
    <connection from="gneE0" to="gneE4" fromLane="5" toLane="4" via=":gneJ1_1_4" dir="s" state="M"/>
    <connection from="gneE3" to="gneE0" fromLane="0" toLane="1" via=":gneJ0_1_0" dir="s" state="M"/>
    <connection from="gneE3" to="gneE0" fromLane="1" toLane="2" via=":gneJ0_1_1" dir="s" state="M"/>
    <connection from="gneE3" to="gneE0" fromLane="2" toLane="3" via=":gneJ0_1_2" dir="s" state="M"/>
    <connection from="gneE3" to="gneE0" fromLane="3" toLane="4" via=":gneJ0_1_3" dir="s" state="M"/>
    <connection from="gneE3" to="gneE0" fromLane="4" toLane="5" via=":gneJ0_1_4" dir="s" state="M"/>

    <connection from=":gneJ0_0" to="gneE0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":gneJ0_1" to="gneE0" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":gneJ0_1" to="gneE0" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":gneJ0_1" to="gneE0" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":gneJ0_1" to="gneE0" fromLane="3" toLane="4" dir="s" state="M"/>
    <connection from=":gneJ0_1" to="gneE0" fromLane="4" toLane="5" dir="s" state="M"/>
    <connection from=":gneJ1_0" to="E4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":gneJ1_1" to="gneE4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":gneJ1_1" to="gneE4" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":gneJ1_1" to="gneE4" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":gneJ1_1" to="gneE4" fromLane="3" toLane="3" dir="s" state="M"/>
    <connection from=":gneJ1_1" to="gneE4" fromLane="4" toLane="4" dir="s" state="M"/>

</net>
