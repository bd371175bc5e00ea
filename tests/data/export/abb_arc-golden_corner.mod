MODULE golden_corner
  ! seamteach: 3 points, weld speed 8 mm/s, work 0 deg, travel 10 deg
  PERS tooldata tTorch := [TRUE,[[0.0000,0.0000,300.0000],[1.00000000,0.00000000,0.00000000,0.00000000]],[1,[0,0,100],[1,0,0,0],0,0,0]];
  PERS wobjdata wSeam := [FALSE,TRUE,"",[[800.0000,-150.0000,420.0000],[0.95282607,-0.01182953,0.04945036,0.29922767]],[[0,0,0],[1,0,0,0]]];
  CONST speeddata vWeld := [8.000,500,5000,1000];
  PERS seamdata sm1 := [0,0,[0,0,0,0,0,0,0,0,0],0,0,0,0,0,[0,0,0,0,0,0,0,0,0],0,0,[0,0,0,0,0,0,0,0,0],0,0,[0,0,0,0,0,0,0,0,0]];
  PERS welddata wd1 := [8.000,0,[0,0,0,0,0,0,0,0,0],[0,0,0,0,0,0,0,0,0]];
  CONST robtarget p0 := [[0.0000,0.0000,0.0000],[0.06162842,-0.70441603,-0.70441603,-0.06162842],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
  CONST robtarget p1 := [[0.0000,20.0000,0.0000],[0.05418173,-0.78030215,-0.61929995,-0.06826759],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
  CONST robtarget p2 := [[9.3262,40.0000,0.0000],[0.04682875,-0.84018209,-0.53525502,-0.07350641],[0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];

  PROC main()
    ConfL\Off;
    MoveL RelTool(p0,0,0,-20.000), v100, z5, tTorch\WObj:=wSeam;
    ArcLStart p0, vWeld, sm1, wd1, fine, tTorch\WObj:=wSeam;
    ArcL p1, vWeld, sm1, wd1, z1, tTorch\WObj:=wSeam;
    ArcLEnd p2, vWeld, sm1, wd1, fine, tTorch\WObj:=wSeam;
    MoveL RelTool(p2,0,0,-20.000), v100, z5, tTorch\WObj:=wSeam;
    ConfL\On;
  ENDPROC
ENDMODULE
