"""Index layout of the arrays the compiled engine kernel exchanges with Python.

The kernel (``dynamics.py``) works on flat float64 arrays so that numba can compile
it; this module is the single place that says which slot holds what. Python code
reads and writes these arrays only through the names below.

State vector ``x`` (``N_STATE`` entries, SI units):

==========  ============  ==========================================
index       name          meaning
==========  ============  ==========================================
``X_WF``    ``w_f``       HPFTP shaft speed [rad/s]
``X_WO``    ``w_o``       HPOTP shaft speed [rad/s]
``X_PFPB``  ``p_fpb``     fuel preburner pressure [Pa]
``X_POPB``  ``p_opb``     oxidizer preburner pressure [Pa]
``X_PHGM``  ``p_hgm``     hot-gas manifold (turbine exhaust) pressure [Pa]
``X_PC``    ``p_c``       main combustion chamber pressure [Pa]
``X_OPOV``  ``th_opov``   OPOV position [deg]
``X_FPOV``  ``th_fpov``   FPOV position [deg]
``X_CCV``   ``ccv``       CCV position [fraction open, 0..1]
==========  ============  ==========================================
"""

from __future__ import annotations

# --- state -----------------------------------------------------------------
X_WF, X_WO, X_PFPB, X_POPB, X_PHGM, X_PC, X_OPOV, X_FPOV, X_CCV = range(9)
N_STATE = 9
STATE_NAMES = ("w_f", "w_o", "p_fpb", "p_opb", "p_hgm", "p_c", "th_opov", "th_fpov", "ccv")

# --- scratch (warm starts of the quasi-static liquid network) ---------------
S_POD, S_PBD, S_PFD = range(3)
N_SCRATCH = 3

# --- coefficients (built by parameters.calibrate) ---------------------------
(
    C_P_OI,  # HPOTP inlet pressure [Pa]
    C_P_FI,  # HPFTP inlet pressure [Pa]
    C_P_AMB,  # ambient pressure for leaks [Pa]
    C_RHO_O,  # LOX density for orifice flow [kg/m^3]
    C_RHO_F,  # LH2 density for orifice flow [kg/m^3]
    C_RHOEFF_OM,  # effective density for HPOTP main pump work [kg/m^3]
    C_RHOEFF_OB,  # effective density for boost pump work [kg/m^3]
    C_RHOEFF_F,  # effective density for HPFTP work [kg/m^3]
    # pump maps: design speed [rad/s], design flow [kg/s], design rise [Pa], eta_d
    C_OM_W,
    C_OM_M,
    C_OM_DP,
    C_OM_ETA,
    C_OB_W,
    C_OB_M,
    C_OB_DP,
    C_OB_ETA,
    C_F_W,
    C_F_M,
    C_F_DP,
    C_F_ETA,
    C_HEAD_A0,  # shutoff head / design head at design speed
    C_ETA_CURV,  # pump efficiency curvature in flow coefficient
    # orifices: CdA [m^2]
    C_A_MOV,  # main oxidizer path (MOV + injector)
    C_A_REC,  # LPOTP turbine drive recirculation
    C_A_OPOV,  # OPOV area at its design angle
    C_A_FPOV,  # FPOV area at its design angle
    C_TH_OPOV_D,  # OPOV design angle [deg]
    C_TH_FPOV_D,  # FPOV design angle [deg]
    C_VALVE_K,  # valve characteristic exponent
    C_A_COOL,  # coolant circuit (MFV + jackets + CCV/nozzle) at CCV open
    C_COOL_NOZ,  # share of coolant conductance that bypasses the CCV
    C_A_FFPB,  # fuel injector of the FPB
    C_A_FOPB,  # fuel injector of the OPB
    C_A_FMCC,  # fuel that bypasses the preburners (to the MCC)
    C_A_HG,  # hot-gas injector, HGM -> MCC
    C_A_LEAK_F,  # fuel leak area per unit leak fraction
    C_A_LEAK_O,  # ox leak area per unit leak fraction
    # turbines: Stodola flow constant, design efficiency, design speed, design c0
    C_KT_F,
    C_ETAT_F,
    C_TF_W,
    C_TF_C0,
    C_KT_O,
    C_ETAT_O,
    C_TO_W,
    C_TO_C0,
    # rotors and volumes
    C_J_F,
    C_J_O,
    C_V_FPB,
    C_V_OPB,
    C_V_HGM,
    C_V_MCC,
    C_A_THROAT,  # nozzle throat area times c* efficiency [m^2]
    # actuators
    C_ACT_TAU,
    C_ACT_RATE,
    C_CCV_TAU,
    C_CCV_RATE,
    C_CCV_MIN,
    C_CCV_P_LO,
    C_CCV_P_HI,  # CCV schedule: open fraction at/below P_LO
    C_PC_RPL,  # chamber pressure at 100% rated power level [Pa]
    C_VALVE_MAX,  # full travel of OPOV and FPOV [deg]
    C_DP_REG,  # orifice regularisation pressure [Pa]
    # actuator imperfections per valve (none by default: the gap tool's blind check
    # hides them in the integration, and they model a worn servo)
    C_OPOV_K_X,  # OPOV valve-characteristic exponent factor [-] (1)
    C_FPOV_K_X,  # FPOV valve-characteristic exponent factor [-] (1)
    C_OPOV_TAU_X,  # OPOV servo time constant added [s] (0)
    C_FPOV_TAU_X,  # FPOV servo time constant added [s] (0)
    C_OPOV_SLEW,  # OPOV slew-rate limit [deg/s] (inf: the actuator's own)
    C_FPOV_SLEW,  # FPOV slew-rate limit [deg/s] (inf)
    C_OPOV_PLAY,  # OPOV servo play (dead zone width of the position error) [deg] (0)
    C_FPOV_PLAY,  # FPOV servo play [deg] (0)
) = range(70)
N_COEF = 70

# --- faults (one row per run) -----------------------------------------------
(
    F_OPOV_STUCK,
    F_OPOV_STUCK_T,
    F_FPOV_STUCK,
    F_FPOV_STUCK_T,
    F_OPOV_FROZEN_T,
    F_FPOV_FROZEN_T,
    F_OPOV_DRIFT,
    F_OPOV_DRIFT_T,
    F_FPOV_DRIFT,
    F_FPOV_DRIFT_T,
    F_HPFT_EFF,
    F_HPFT_EFF_T,
    F_HPOT_EFF,
    F_HPOT_EFF_T,
    F_FUEL_LEAK,
    F_FUEL_LEAK_T,
    F_OX_LEAK,
    F_OX_LEAK_T,
) = range(18)
N_FAULT = 18

# --- auxiliary outputs (what a sample records besides the state) -------------
AUX_NAMES = (
    "pc_psia",
    "mr",
    "s_hpft_rpm",
    "s_hpot_rpm",
    "p_fpb_psia",
    "p_opb_psia",
    "t_fpb_k",
    "t_opb_k",
    "p_hgm_psia",
    "t_mcc_k",
    "mr_fpb",
    "mr_opb",
    "flow_ox_lbs",
    "flow_fuel_lbs",
    "flow_total_lbs",
    "flow_fpov_lbs",
    "flow_opov_lbs",
    "p_hpotp_dis_psia",
    "p_boost_dis_psia",
    "p_hpftp_dis_psia",
    "power_hpft_hp",
    "power_hpot_hp",
    "power_hpftp_hp",
    "power_hpotp_hp",
    "opov_pos_deg",
    "fpov_pos_deg",
    "ccv_pos_frac",
    "leak_flow_lbs",
    "flow_hpft_lbs",
    "flow_hpot_lbs",
    "flow_hg_lbs",
    "flow_nozzle_lbs",
    "flow_fuel_fpb_lbs",
    "flow_fuel_opb_lbs",
    "flow_fuel_mcc_lbs",
    "flow_mov_lbs",
    "flow_hpotp_lbs",
    "flow_boost_lbs",
    "flow_recirc_lbs",
    "flow_hpftp_lbs",
    "p_fuel_manifold_psia",
)
N_AUX = len(AUX_NAMES)
(
    A_PC,
    A_MR,
    A_SF,
    A_SO,
    A_PFPB,
    A_POPB,
    A_TFPB,
    A_TOPB,
    A_PHGM,
    A_TMCC,
    A_MRFPB,
    A_MROPB,
    A_FOX,
    A_FFUEL,
    A_FTOT,
    A_FFPOV,
    A_FOPOV,
    A_POD,
    A_PBD,
    A_PFD,
    A_PWTF,
    A_PWTO,
    A_PWPF,
    A_PWPO,
    A_OPOV,
    A_FPOV,
    A_CCV,
    A_LEAK,
    A_FTF,
    A_FTO,
    A_FHG,
    A_FNOZ,
    A_FFFPB,
    A_FFOPB,
    A_FFMCC,
    A_FMOV,
    A_FOM,
    A_FOB,
    A_FREC,
    A_FFP,
    A_PFM,
) = range(41)

AUX_UNITS = {
    "pc_psia": "psia",
    "mr": "-",
    "s_hpft_rpm": "rpm",
    "s_hpot_rpm": "rpm",
    "p_fpb_psia": "psia",
    "p_opb_psia": "psia",
    "t_fpb_k": "K",
    "t_opb_k": "K",
    "p_hgm_psia": "psia",
    "t_mcc_k": "K",
    "mr_fpb": "-",
    "mr_opb": "-",
    "flow_ox_lbs": "lb/s",
    "flow_fuel_lbs": "lb/s",
    "flow_total_lbs": "lb/s",
    "flow_fpov_lbs": "lb/s",
    "flow_opov_lbs": "lb/s",
    "p_hpotp_dis_psia": "psia",
    "p_boost_dis_psia": "psia",
    "p_hpftp_dis_psia": "psia",
    "power_hpft_hp": "hp",
    "power_hpot_hp": "hp",
    "power_hpftp_hp": "hp",
    "power_hpotp_hp": "hp",
    "opov_pos_deg": "deg",
    "fpov_pos_deg": "deg",
    "ccv_pos_frac": "-",
    "leak_flow_lbs": "lb/s",
    "flow_hpft_lbs": "lb/s",
    "flow_hpot_lbs": "lb/s",
    "flow_hg_lbs": "lb/s",
    "flow_nozzle_lbs": "lb/s",
    "flow_fuel_fpb_lbs": "lb/s",
    "flow_fuel_opb_lbs": "lb/s",
    "flow_fuel_mcc_lbs": "lb/s",
    "flow_mov_lbs": "lb/s",
    "flow_hpotp_lbs": "lb/s",
    "flow_boost_lbs": "lb/s",
    "flow_recirc_lbs": "lb/s",
    "flow_hpftp_lbs": "lb/s",
    "p_fuel_manifold_psia": "psia",
}

PSI = 6894.757293168  # Pa per psi
LB = 0.45359237  # kg per lb
HP = 745.69987158227  # W per mechanical horsepower
RPM = 60.0 / (2.0 * 3.141592653589793)  # rpm per rad/s
