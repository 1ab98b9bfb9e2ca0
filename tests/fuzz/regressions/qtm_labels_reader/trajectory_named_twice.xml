<QTM_Label_List_Ver_1.00><Trajectories>
<Trajectory><Name>A</Name></Trajectory>
<Trajectory><Name>B</Name></Trajectory>
<Trajectory><Name> A </Name></Trajectory>
</Trajectories><Bones><Bone><Index Low="1" High="3"/></Bone></Bones></QTM_Label_List_Ver_1.00>
