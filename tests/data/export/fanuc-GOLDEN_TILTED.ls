/PROG  GOLDEN_TILTED
/ATTR
OWNER		= MNEDITOR;
COMMENT		= "seamteach";
PROG_SIZE	= 0;
CREATE		= DATE 26-12-14  TIME 12:00:00;
MODIFIED	= DATE 26-12-14  TIME 12:00:00;
FILE_NAME	= ;
VERSION		= 0;
LINE_COUNT	= 22;
MEMORY_SIZE	= 0;
PROTECT		= READ_WRITE;
TCD:  STACK_SIZE	= 0,
      TASK_PRIORITY	= 50,
      TIME_SLICE	= 0,
      BUSY_LAMP_OFF	= 0,
      ABORT_REQUEST	= 0,
      PAUSE_REQUEST	= 0;
DEFAULT_GROUP	= 1,*,*,*,*;
CONTROL_CODE	= 00000000 00000000;
/MN
   1:  ! seamteach program GOLDEN_TILTED: 7 targets, 2 exact stops, 5 blends, 0 corner turns ;
   2:  ! weld 40.0 mm at 10 mm/s: 4.0 s, tolerance 0.05 mm, 0.5 deg ;
   3:  ! torch: work -8 deg, travel 10 deg (push > 0), dry run (arc off) ;
   4:  ! approach/retract 20 mm along the tool axis at 50 mm/s ;
   5:  ! cell setup (not stored): tool 3 TCP [12.000, 0.000, 380.000] mm, quaternion wxyz [0.984808, 0.000000, 0.173648, 0.000000], 4.2 kg ;
   6:  ! work object 2: [800.000, -150.000, 420.000] mm, quaternion wxyz [0.952826, -0.011830, 0.049450, 0.299228], home [0, -30, 60, 0, 60, 0] deg ;
   7:  ! CNT50 rounding must stay within 1 mm ;
   8:  ! UFRAME[2] = X 800.000 Y -150.000 Z 420.000 W 0.4061 P 5.8149 R 34.8896 ;
   9:  ! UTOOL[3] = X 12.000 Y 0.000 Z 380.000 W 0.0000 P 20.0000 R 0.0000 ;
  10:  UFRAME_NUM=2 ;
  11:  UTOOL_NUM=3 ;
  12:J P[1] 20% FINE    ;
  13:J P[2] 20% FINE    ;
  14:L P[3] 50mm/sec FINE    ;
  15:L P[4] 10mm/sec CNT50    ;
  16:L P[5] 10mm/sec CNT50    ;
  17:L P[6] 10mm/sec CNT50    ;
  18:L P[7] 10mm/sec CNT50    ;
  19:L P[8] 10mm/sec CNT50    ;
  20:L P[9] 10mm/sec FINE    ;
  21:L P[10] 50mm/sec FINE    ;
  22:J P[11] 20% FINE    ;
/POS
P[1]{
   GP1:
	UF : 2, UT : 3,
	J1=      0.000 deg,	J2=    -30.000 deg,	J3=     60.000 deg,
	J4=      0.000 deg,	J5=     60.000 deg,	J6=      0.000 deg
};
P[2]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      7.195  mm,	Y =     -3.295  mm,	Z =     18.368  mm,
	W =  -157.7771 deg,	P =    -7.2219 deg,	R =    82.4962 deg
};
P[3]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =      0.000  mm,	Z =      0.000  mm,
	W =  -157.7771 deg,	P =    -7.2219 deg,	R =    82.4962 deg
};
P[4]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.339  mm,	Y =      9.000  mm,	Z =     -0.196  mm,
	W =  -157.7095 deg,	P =    -7.7651 deg,	R =    83.4354 deg
};
P[5]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.432  mm,	Y =     15.000  mm,	Z =     -0.249  mm,
	W =  -157.6279 deg,	P =    -8.5484 deg,	R =    84.7878 deg
};
P[6]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.374  mm,	Y =     21.000  mm,	Z =     -0.216  mm,
	W =  -157.5625 deg,	P =    -9.3688 deg,	R =    86.2030 deg
};
P[7]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.104  mm,	Y =     29.000  mm,	Z =     -0.060  mm,
	W =  -157.5245 deg,	P =   -10.0333 deg,	R =    87.3495 deg
};
P[8]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =     -0.229  mm,	Y =     37.000  mm,	Z =      0.132  mm,
	W =  -157.5332 deg,	P =    -9.8582 deg,	R =    87.0473 deg
};
P[9]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =     -0.328  mm,	Y =     40.000  mm,	Z =      0.189  mm,
	W =  -157.5486 deg,	P =    -9.5859 deg,	R =    86.5775 deg
};
P[10]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      7.113  mm,	Y =     36.471  mm,	Z =     18.415  mm,
	W =  -157.5486 deg,	P =    -9.5859 deg,	R =    86.5775 deg
};
P[11]{
   GP1:
	UF : 2, UT : 3,
	J1=      0.000 deg,	J2=    -30.000 deg,	J3=     60.000 deg,
	J4=      0.000 deg,	J5=     60.000 deg,	J6=      0.000 deg
};
/END
