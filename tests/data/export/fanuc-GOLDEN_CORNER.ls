/PROG  GOLDEN_CORNER
/ATTR
OWNER		= MNEDITOR;
COMMENT		= "seamteach";
PROG_SIZE	= 0;
CREATE		= DATE 26-12-14  TIME 12:00:00;
MODIFIED	= DATE 26-12-14  TIME 12:00:00;
FILE_NAME	= ;
VERSION		= 0;
LINE_COUNT	= 7;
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
   1:  ! UFRAME[1] = X 800.000 Y -150.000 Z 420.000 W 0.4061 P 5.8149 R 34.8896 ;
   2:  ! UTOOL[1] = X 0.000 Y 0.000 Z 300.000 W 0.0000 P 0.0000 R 0.0000 ;
   3:  UFRAME_NUM=1 ;
   4:  UTOOL_NUM=1 ;
   5:L P[1] 8mm/sec FINE    ;
   6:L P[2] 8mm/sec CNT100    ;
   7:L P[3] 8mm/sec FINE    ;
/POS
P[1]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =      0.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    90.0000 deg
};
P[2]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =      0.000  mm,	Y =     20.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    76.8757 deg
};
P[3]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =      9.326  mm,	Y =     40.000  mm,	Z =      0.000  mm,
	W =   180.0000 deg,	P =   -10.0000 deg,	R =    65.0000 deg
};
/END
