MODULE Compensated
    ! Compensated targets written by station 0.1.0 on 2026-01-02 03:04:05 UTC
    ! calibration cal.json, SHA-256 0000000000000000000000000000000000000000000000000000000000000000
    ! robot ABB IRB 120, serial virtual-0
    ! robtargets are for the TCP [[-25.0066,-0.4648,44.7266],[1.00000000,0.00000000,0.00000000,0.00000000]] in tool0 (hook): use the same tooldata in MoveJ/MoveL
    ! jt_<name>: corrected joints for MoveAbsJ; <name>: their nominal pose for MoveJ/MoveL
    ! Positions are compensated within the calibration's envelope; orientation comes from the
    ! kinematic model (a single cable does not measure it); payload deflection and temperature are not compensated.
    ! 4 of 5 targets compensated
    ! not compensated: far (outside_limits)
    CONST jointtarget jt_home := [[-0.010172,-0.088324,0.175591,0.192622,29.875183,-0.195747],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST robtarget home := [[415.3062,-0.3305,592.9072],[0.50028485,-0.00055905,0.86586052,0.00055518],[-1,0,-1,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST jointtarget jt_p10 := [[10.126784,20.186906,-30.154351,40.071736,-50.140508,59.957759],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST robtarget p10 := [[439.7862,-2.1300,735.4818],[0.66028822,0.38388395,0.08884573,0.63934265],[0,0,0,1],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST jointtarget jt_p20 := [[-120.396004,34.890221,20.034223,-149.927320,79.857959,-300.107042],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST robtarget p20 := [[-281.7543,-406.0357,340.3097],[0.49556552,-0.24118059,-0.51876922,0.65354819],[-2,-2,-4,0],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST jointtarget jt_p30 := [[149.889104,-40.431861,-99.070013,98.656797,-20.119837,391.553198],[9E9,9E9,9E9,9E9,9E9,9E9]];
    CONST robtarget p30 := [[472.9441,-208.1292,721.8816],[0.74033821,-0.22088432,0.35584886,-0.52581464],[1,1,4,7],[9E9,9E9,9E9,9E9,9E9,9E9]];
ENDMODULE
