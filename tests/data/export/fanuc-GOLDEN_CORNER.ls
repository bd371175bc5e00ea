/PROG  GOLDEN_CORNER
/ATTR
OWNER		= MNEDITOR;
COMMENT		= "seamteach";
PROG_SIZE	= 0;
CREATE		= DATE 26-12-14  TIME 12:00:00;
MODIFIED	= DATE 26-12-14  TIME 12:00:00;
FILE_NAME	= ;
VERSION		= 0;
LINE_COUNT	= 20;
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
   1:  ! seamteach program GOLDEN_CORNER: 4 targets, 4 exact stops, 0 blends, 1 corner turns ;
   2:  ! weld 100.0 mm at 8 mm/s: 15.5 s, tolerance 0.05 mm, 0.5 deg ;
   3:  ! torch: work 0 deg, travel 10 deg (push > 0), WELD ON ;
   4:  ! approach/retract 20 mm along the tool axis at 50 mm/s ;
   5:  ! cell setup version 1: tool 3 TCP [12.000, 0.000, 380.000] mm, quaternion wxyz [0.984808, 0.000000, 0.173648, 0.000000], 4.2 kg ;
   6:  ! work object 2: [800.000, -150.000, 420.000] mm, quaternion wxyz [0.952826, -0.011830, 0.049450, 0.299228], home [0, -30, 60, 0, 60, 0] deg ;
   7:  ! UFRAME[2] = X 800.000 Y -150.000 Z 420.000 W 0.4061 P 5.8149 R 34.8896 ;
   8:  ! UTOOL[3] = X 12.000 Y 0.000 Z 380.000 W 0.0000 P 20.0000 R 0.0000 ;
   9:  UFRAME_NUM=2 ;
  10:  UTOOL_NUM=3 ;
  11:J P[1] 20% FINE    ;
  12:J P[2] 20% FINE    ;
  13:L P[3] 50mm/sec FINE    ;
  14:  Arc Start[1] ;
  15:L P[4] 8mm/sec FINE    ;
  16:L P[5] 30deg/sec FINE    ;
  17:L P[6] 8mm/sec FINE    ;
  18:  Arc End[1] ;
  19:L P[7] 50mm/sec FINE    ;
  20:J P[8] 20% FINE    ;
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
	X =      0.000  mm,	Y =     -3.473  mm,	Z =     19.696  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    90.0000 deg
};
P[3]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =      0.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    90.0000 deg
};
P[4]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =     50.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    90.0000 deg
};
P[5]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =     50.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =     0.0000 deg
};
P[6]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =     50.000  mm,	Y =     50.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =     0.0000 deg
};
P[7]{
   GP1:
	UF : 2, UT : 3,		CONFIG : 'N U T, 0, 0, 0',
	X =     46.527  mm,	Y =     50.000  mm,	Z =     19.696  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =     0.0000 deg
};
P[8]{
   GP1:
	UF : 2, UT : 3,
	J1=      0.000 deg,	J2=    -30.000 deg,	J3=     60.000 deg,
	J4=      0.000 deg,	J5=     60.000 deg,	J6=      0.000 deg
};
/END
