#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
/* The plant of quadftc.plant.model written in C, the same arithmetic in the same order
   (no fused multiply-add), for bench_plant_c.py: params.h (written by it) holds the packed
   vehicle, the slots and the start state. */
#include "params.h"
static inline double motor_rate(double w, double c, const double *vp) {
  double e = c - w; return e < 0 ? vp[V_KM_DOWN] * e : vp[V_KM_UP] * e; }
static void deriv(const double *x, const double *cmd, const double *eff, const double *wind,
                  const double *vp, double *dx) {
  double q0 = x[6], q1 = x[7], q2 = x[8], q3 = x[9], pr = x[10], qr = x[11], rr = x[12];
  double s[4], o[4], d[4];
  for (int i = 0; i < 4; i++) { s[i] = eff[i] * x[13 + i] * fabs(x[13 + i]); o[i] = eff[i] * x[13 + i]; }
  const double *k = vp + V_MIX;
  double u1 = k[0]*s[0]+k[1]*s[1]+k[2]*s[2]+k[3]*s[3];
  double u2 = k[4]*s[0]+k[5]*s[1]+k[6]*s[2]+k[7]*s[3];
  double u3 = k[8]*s[0]+k[9]*s[1]+k[10]*s[2]+k[11]*s[3];
  double u4 = k[12]*s[0]+k[13]*s[1]+k[14]*s[2]+k[15]*s[3];
  const double *sn = vp + V_SENSE;
  double om = sn[0]*o[0]+sn[1]*o[1]+sn[2]*o[2]+sn[3]*o[3];
  for (int i = 0; i < 4; i++) d[i] = motor_rate(x[13 + i], cmd[i], vp);
  u4 += -vp[V_REACT] * vp[V_JR] * (sn[0]*eff[0]*d[0]+sn[1]*eff[1]*d[1]+sn[2]*eff[2]*d[2]+sn[3]*eff[3]*d[3]);
  double im = 1.0 / vp[V_M];
  double ax = wind[0]-x[3], ay = wind[1]-x[4], az = wind[2]-x[5];
  double yx = 2*(q1*q2-q0*q3), yy = 1-2*(q1*q1+q3*q3), yz = 2*(q2*q3+q0*q1);
  double zx = 2*(q1*q3+q0*q2), zy = 2*(q2*q3-q0*q1), zz = 1-2*(q1*q1+q2*q2);
  double cx = vp[V_DRAG_T];
  double dy = (vp[V_DRAG_T+1]-cx)*(yx*ax+yy*ay+yz*az), dz = (vp[V_DRAG_T+2]-cx)*(zx*ax+zy*ay+zz*az);
  double fx = zx*u1+cx*ax+dy*yx+dz*zx, fy = zy*u1+cx*ay+dy*yy+dz*zy, fz = zz*u1+cx*az+dy*yz+dz*zz;
  double h = vp[V_JR]*vp[V_GYRO]*om; const double *I = vp + V_I, *J = vp + V_IINV;
  double lx = I[0]*pr+I[1]*qr+I[2]*rr, ly = I[3]*pr+I[4]*qr+I[5]*rr, lz = I[6]*pr+I[7]*qr+I[8]*rr+h;
  const double *dl = vp + V_DRAG_RL, *dq = vp + V_DRAG_RQ;
  double mx = u2-(qr*lz-rr*ly)-dl[0]*pr-dq[0]*pr*fabs(pr);
  double my = u3-(rr*lx-pr*lz)-dl[1]*qr-dq[1]*qr*fabs(qr);
  double mz = u4-(pr*ly-qr*lx)-dl[2]*rr-dq[2]*rr*fabs(rr);
  dx[0]=x[3]; dx[1]=x[4]; dx[2]=x[5];
  dx[3]=fx*im; dx[4]=fy*im; dx[5]=fz*im-vp[V_G];
  dx[6]=0.5*(-q1*pr-q2*qr-q3*rr); dx[7]=0.5*(q0*pr+q2*rr-q3*qr);
  dx[8]=0.5*(q0*qr+q3*pr-q1*rr); dx[9]=0.5*(q0*rr+q1*qr-q2*pr);
  dx[10]=J[0]*mx+J[1]*my+J[2]*mz; dx[11]=J[3]*mx+J[4]*my+J[5]*mz; dx[12]=J[6]*mx+J[7]*my+J[8]*mz;
  for (int i = 0; i < 4; i++) dx[13+i] = d[i];
}
static void rk4(double *x, const double *cmd, const double *eff, const double *wind, const double *vp, double dt) {
  double k1[NX], k2[NX], k3[NX], k4[NX], xt[NX];
  deriv(x, cmd, eff, wind, vp, k1);
  for (int i = 0; i < NX; i++) xt[i] = x[i] + 0.5*dt*k1[i];
  deriv(xt, cmd, eff, wind, vp, k2);
  for (int i = 0; i < NX; i++) xt[i] = x[i] + 0.5*dt*k2[i];
  deriv(xt, cmd, eff, wind, vp, k3);
  for (int i = 0; i < NX; i++) xt[i] = x[i] + dt*k3[i];
  deriv(xt, cmd, eff, wind, vp, k4);
  for (int i = 0; i < NX; i++) x[i] += dt/6.0*(k1[i]+2.0*k2[i]+2.0*k3[i]+k4[i]);
  for (int i = 13; i < 17; i++) if (fabs(x[i]) < REST_SPEED) x[i] = 0.0;
  double nq = sqrt(x[6]*x[6]+x[7]*x[7]+x[8]*x[8]+x[9]*x[9]);
  for (int i = 6; i < 10; i++) x[i] /= nq;
}
int main(void) {
  double vp[NVP]; memcpy(vp, VP, sizeof vp);
  double best = 1e9, x[NX];
  for (int rep = 0; rep < REPEATS; rep++) {
    double cmd[4], eff[4] = {1, 1, 1, 1}, wind[3] = {0, 0, 0};
    memcpy(x, X0, sizeof x);
    for (int i = 0; i < 4; i++) cmd[i] = CMD[i];
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (int n = 0; n < STEPS; n++) rk4(x, cmd, eff, wind, vp, DT);
    clock_gettime(CLOCK_MONOTONIC, &b);
    double t = (b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6;
    if (t < best) best = t;
  }
  for (int i = 0; i < NX; i++) printf("%.17g ", x[i]);
  printf("\n%.6f\n", best);
  return 0;
}
