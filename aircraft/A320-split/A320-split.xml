<?xml version="1.0"?>
<fdm_config xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" name="A320-split" version="2.0" release="BETA" xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">
  <fileheader>
    <author> Unknown </author>
    <filecreationdate>2003-01-01</filecreationdate>
    <version> Version </version>
    <description> Airbus A320 </description>
    <note>
        This model was created using publicly available data, publicly available
        technical reports, textbooks, and guesses. It contains no proprietary or
        restricted data. If this model has been validated at all, it would be
        only to the extent that it seems to "fly right", and that it possibly
        complies with published, publicly known, performance data (maximum speed,
        endurance, etc.). Thus, this model is meant for educational and entertainment
        purposes only.

        This simulation model is not endorsed by the manufacturer. This model is not
        to be sold.
      </note>
    <note>Derived by ftmpc (aircraft/build_model.py) from the jsbsim 1.3.3 A320: four split elevators li, ri, lo, ro with third-order actuators, rate and travel limits, fault-settable travel, per-surface aerodynamics. Do not edit by hand: regenerate with `python -m aircraft.build_model`.</note>
  </fileheader>
  <metrics>
    <wingarea unit="FT2"> 1317 </wingarea>
    <wingspan unit="FT"> 111.3 </wingspan>
    <chord unit="FT"> 14.1 </chord>
    <htailarea unit="FT2"> 333.6 </htailarea>
    <htailarm unit="FT"> 44.4 </htailarm>
    <vtailarea unit="FT2"> 231.3 </vtailarea>
    <vtailarm unit="FT"> 0 </vtailarm>
    <location name="AERORP" unit="IN">
      <x> 672 </x>
      <y> 0 </y>
      <z> 20 </z>
    </location>
    <location name="EYEPOINT" unit="IN">
      <x> 80 </x>
      <y> -30 </y>
      <z> 70 </z>
    </location>
    <location name="VRP" unit="IN">
      <x> 661.1 </x>
      <y> 0 </y>
      <z> -37 </z>
    </location>
  </metrics>
  <mass_balance negated_crossproduct_inertia="true">
    <ixx unit="SLUG*FT2"> 942877 </ixx>
    <iyy unit="SLUG*FT2"> 2.78892e+06 </iyy>
    <izz unit="SLUG*FT2"> 3.59757e+06 </izz>
    <ixy unit="SLUG*FT2"> -0 </ixy>
    <ixz unit="SLUG*FT2"> -10000 </ixz>
    <iyz unit="SLUG*FT2"> -0 </iyz>
    <emptywt unit="LBS"> 111000 </emptywt>
    <location name="CG" unit="IN">
      <x> 672 </x>
      <y> 0 </y>
      <z> -40 </z>
    </location>
  </mass_balance>
  <ground_reactions>
    <contact type="BOGEY" name="NOSE_LG">
      <location unit="IN">
        <x> 196.1 </x>
        <y> 0 </y>
        <z> -138.2 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.8 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 100000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 5000 </damping_coeff>
      <max_steer unit="DEG"> 5 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>1</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MLG">
      <location unit="IN">
        <x> 688.7 </x>
        <y> -144.4 </y>
        <z> -142 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.8 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 150000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 12000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> LEFT </brake_group>
      <retractable>1</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MLG">
      <location unit="IN">
        <x> 688.7 </x>
        <y> 144.4 </y>
        <z> -142 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.8 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 150000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 12000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> RIGHT </brake_group>
      <retractable>1</retractable>
    </contact>
    <contact type="BOGEY" name="TAIL_1">
      <location unit="IN">
        <x> 987 </x>
        <y> 0 </y>
        <z> -55.7 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="ENG_1">
      <location unit="IN">
        <x> 515.4 </x>
        <y> 226.2 </y>
        <z> -104.3 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="ENG_2">
      <location unit="IN">
        <x> 515.4 </x>
        <y> -226.2 </y>
        <z> -104.3 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="WING_TIP_1">
      <location unit="IN">
        <x> 846.1 </x>
        <y> -667.6 </y>
        <z> -37.4 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="WING_TIP_2">
      <location unit="IN">
        <x> 846.1 </x>
        <y> 667.6 </y>
        <z> -37.4 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="NOSE_TIP">
      <location unit="IN">
        <x> 0 </x>
        <y> 0 </y>
        <z> 0 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="NOSE_TOP">
      <location unit="IN">
        <x> 131.6 </x>
        <y> 0 </y>
        <z> 92.6 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="TAIL_TOP">
      <location unit="IN">
        <x> 1382.6 </x>
        <y> 0 </y>
        <z> 340 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="TAIL_TIP">
      <location unit="IN">
        <x> 1476.7 </x>
        <y> 0 </y>
        <z> 58.9 </z>
      </location>
      <static_friction> 0.2 </static_friction>
      <dynamic_friction> 0.2 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 1.5e+06 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 60000 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>
  <propulsion>
    <engine file="CFM56_5">
      <feed>0</feed>
      <thruster file="direct">
        <location unit="IN">
          <x> 670 </x>
          <y> -200 </y>
          <z> -45 </z>
        </location>
        <orient unit="DEG">
          <roll> 0.0 </roll>
          <pitch> 0.0 </pitch>
          <yaw> 0.0 </yaw>
        </orient>
      </thruster>
    </engine>
    <engine file="CFM56_5">
      <feed>1</feed>
      <thruster file="direct">
        <location unit="IN">
          <x> 670 </x>
          <y> 200 </y>
          <z> -45 </z>
        </location>
        <orient unit="DEG">
          <roll> 0.0 </roll>
          <pitch> 0.0 </pitch>
          <yaw> 0.0 </yaw>
        </orient>
      </thruster>
    </engine>
    <tank type="FUEL">
      <location unit="IN">
        <x> 600 </x>
        <y> -90 </y>
        <z> -20 </z>
      </location>
      <capacity unit="LBS"> 23940 </capacity>
      <contents unit="LBS"> 15000 </contents>
    </tank>
    <tank type="FUEL">
      <location unit="IN">
        <x> 600 </x>
        <y> 90 </y>
        <z> -20 </z>
      </location>
      <capacity unit="LBS"> 23940 </capacity>
      <contents unit="LBS"> 15000 </contents>
    </tank>
  </propulsion>
  <flight_control name="FCS: A320">
    <property value="1.0">fcs/lateral-hold/enable</property>
    <property value="0">fcs/lateral-hold/phi-ref-rad</property>
    <property value="1.0">fcs/yaw-damper/enable</property>
    <property value="0.0">fcs/autothrust/enable</property>
    <property value="0">fcs/autothrust/cas-ref-kt</property>
    <property value="0">fcs/elevator-li/cmd-deg</property>
    <property value="-30.0">fcs/elevator-li/lower-deg</property>
    <property value="17.0">fcs/elevator-li/upper-deg</property>
    <property value="0">fcs/elevator-li/pos-deg</property>
    <property value="0">fcs/elevator-li/rate-dps</property>
    <property value="0">fcs/elevator-li/acc-dps2</property>
    <property value="0">fcs/elevator-ri/cmd-deg</property>
    <property value="-30.0">fcs/elevator-ri/lower-deg</property>
    <property value="17.0">fcs/elevator-ri/upper-deg</property>
    <property value="0">fcs/elevator-ri/pos-deg</property>
    <property value="0">fcs/elevator-ri/rate-dps</property>
    <property value="0">fcs/elevator-ri/acc-dps2</property>
    <property value="0">fcs/elevator-lo/cmd-deg</property>
    <property value="-30.0">fcs/elevator-lo/lower-deg</property>
    <property value="17.0">fcs/elevator-lo/upper-deg</property>
    <property value="0">fcs/elevator-lo/pos-deg</property>
    <property value="0">fcs/elevator-lo/rate-dps</property>
    <property value="0">fcs/elevator-lo/acc-dps2</property>
    <property value="0">fcs/elevator-ro/cmd-deg</property>
    <property value="-30.0">fcs/elevator-ro/lower-deg</property>
    <property value="17.0">fcs/elevator-ro/upper-deg</property>
    <property value="0">fcs/elevator-ro/pos-deg</property>
    <property value="0">fcs/elevator-ro/rate-dps</property>
    <property value="0">fcs/elevator-ro/acc-dps2</property>
    <channel name="Elevator li">
      <fcs_function name="fcs/elevator-li/u-deg">
        <function>
          <sum>
            <property>fcs/elevator-li/cmd-deg</property>
            <product>
              <sum>
                <property>fcs/pitch-trim-cmd-norm</property>
                <property>fcs/elevator-cmd-norm</property>
              </sum>
              <value>20.0</value>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/n-pos">
        <function>
          <sum>
            <product>
              <value>0.994569406837222</value>
              <property>fcs/elevator-li/pos-deg</property>
            </product>
            <product>
              <value>0.009578547829247866</value>
              <property>fcs/elevator-li/rate-dps</property>
            </product>
            <product>
              <value>3.7912115144607315e-05</value>
              <property>fcs/elevator-li/acc-dps2</property>
            </product>
            <product>
              <value>0.005430593162778071</value>
              <property>fcs/elevator-li/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/n-rate">
        <function>
          <sum>
            <product>
              <value>-1.5164846057842924</value>
              <property>fcs/elevator-li/pos-deg</property>
            </product>
            <product>
              <value>0.8808330614034</value>
              <property>fcs/elevator-li/rate-dps</property>
            </product>
            <product>
              <value>0.0065076665025346715</value>
              <property>fcs/elevator-li/acc-dps2</property>
            </product>
            <product>
              <value>1.5164846057842924</value>
              <property>fcs/elevator-li/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/n-acc">
        <function>
          <sum>
            <product>
              <value>-260.30666010138685</value>
              <property>fcs/elevator-li/pos-deg</property>
            </product>
            <product>
              <value>-21.039484113388305</value>
              <property>fcs/elevator-li/rate-dps</property>
            </product>
            <product>
              <value>0.3537120746980915</value>
              <property>fcs/elevator-li/acc-dps2</property>
            </product>
            <product>
              <value>260.30666010138685</value>
              <property>fcs/elevator-li/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/p-rate">
        <function>
          <max>
            <difference>
              <property>fcs/elevator-li/pos-deg</property>
              <value>0.4</value>
            </difference>
            <min>
              <sum>
                <property>fcs/elevator-li/pos-deg</property>
                <value>0.4</value>
              </sum>
              <property>fcs/elevator-li/n-pos</property>
            </min>
          </max>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/at-stop">
        <function>
          <or>
            <le>
              <property>fcs/elevator-li/p-rate</property>
              <property>fcs/elevator-li/lower-deg</property>
            </le>
            <ge>
              <property>fcs/elevator-li/p-rate</property>
              <property>fcs/elevator-li/upper-deg</property>
            </ge>
          </or>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/pos">
        <function>
          <ifthen>
            <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <max>
              <property>fcs/elevator-li/lower-deg</property>
              <min>
                <property>fcs/elevator-li/upper-deg</property>
                <property>fcs/elevator-li/u-deg</property>
              </min>
            </max>
            <max>
              <property>fcs/elevator-li/lower-deg</property>
              <min>
                <property>fcs/elevator-li/upper-deg</property>
                <property>fcs/elevator-li/p-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-li/pos-deg</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/rate">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-li/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <max>
              <value>-40.0</value>
              <min>
                <value>40.0</value>
                <property>fcs/elevator-li/n-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-li/rate-dps</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/acc">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-li/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <property>fcs/elevator-li/n-acc</property>
          </ifthen>
        </function>
        <output>fcs/elevator-li/acc-dps2</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-li/pos-rad-fn">
        <function>
          <product>
            <property>fcs/elevator-li/pos-deg</property>
            <value>0.017453292519943295</value>
          </product>
        </function>
        <output>fcs/elevator-li/pos-rad</output>
      </fcs_function>
    </channel>
    <channel name="Elevator ri">
      <fcs_function name="fcs/elevator-ri/u-deg">
        <function>
          <sum>
            <property>fcs/elevator-ri/cmd-deg</property>
            <product>
              <sum>
                <property>fcs/pitch-trim-cmd-norm</property>
                <property>fcs/elevator-cmd-norm</property>
              </sum>
              <value>20.0</value>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/n-pos">
        <function>
          <sum>
            <product>
              <value>0.994569406837222</value>
              <property>fcs/elevator-ri/pos-deg</property>
            </product>
            <product>
              <value>0.009578547829247866</value>
              <property>fcs/elevator-ri/rate-dps</property>
            </product>
            <product>
              <value>3.7912115144607315e-05</value>
              <property>fcs/elevator-ri/acc-dps2</property>
            </product>
            <product>
              <value>0.005430593162778071</value>
              <property>fcs/elevator-ri/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/n-rate">
        <function>
          <sum>
            <product>
              <value>-1.5164846057842924</value>
              <property>fcs/elevator-ri/pos-deg</property>
            </product>
            <product>
              <value>0.8808330614034</value>
              <property>fcs/elevator-ri/rate-dps</property>
            </product>
            <product>
              <value>0.0065076665025346715</value>
              <property>fcs/elevator-ri/acc-dps2</property>
            </product>
            <product>
              <value>1.5164846057842924</value>
              <property>fcs/elevator-ri/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/n-acc">
        <function>
          <sum>
            <product>
              <value>-260.30666010138685</value>
              <property>fcs/elevator-ri/pos-deg</property>
            </product>
            <product>
              <value>-21.039484113388305</value>
              <property>fcs/elevator-ri/rate-dps</property>
            </product>
            <product>
              <value>0.3537120746980915</value>
              <property>fcs/elevator-ri/acc-dps2</property>
            </product>
            <product>
              <value>260.30666010138685</value>
              <property>fcs/elevator-ri/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/p-rate">
        <function>
          <max>
            <difference>
              <property>fcs/elevator-ri/pos-deg</property>
              <value>0.4</value>
            </difference>
            <min>
              <sum>
                <property>fcs/elevator-ri/pos-deg</property>
                <value>0.4</value>
              </sum>
              <property>fcs/elevator-ri/n-pos</property>
            </min>
          </max>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/at-stop">
        <function>
          <or>
            <le>
              <property>fcs/elevator-ri/p-rate</property>
              <property>fcs/elevator-ri/lower-deg</property>
            </le>
            <ge>
              <property>fcs/elevator-ri/p-rate</property>
              <property>fcs/elevator-ri/upper-deg</property>
            </ge>
          </or>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/pos">
        <function>
          <ifthen>
            <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <max>
              <property>fcs/elevator-ri/lower-deg</property>
              <min>
                <property>fcs/elevator-ri/upper-deg</property>
                <property>fcs/elevator-ri/u-deg</property>
              </min>
            </max>
            <max>
              <property>fcs/elevator-ri/lower-deg</property>
              <min>
                <property>fcs/elevator-ri/upper-deg</property>
                <property>fcs/elevator-ri/p-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-ri/pos-deg</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/rate">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-ri/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <max>
              <value>-40.0</value>
              <min>
                <value>40.0</value>
                <property>fcs/elevator-ri/n-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-ri/rate-dps</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/acc">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-ri/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <property>fcs/elevator-ri/n-acc</property>
          </ifthen>
        </function>
        <output>fcs/elevator-ri/acc-dps2</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ri/pos-rad-fn">
        <function>
          <product>
            <property>fcs/elevator-ri/pos-deg</property>
            <value>0.017453292519943295</value>
          </product>
        </function>
        <output>fcs/elevator-ri/pos-rad</output>
      </fcs_function>
    </channel>
    <channel name="Elevator lo">
      <fcs_function name="fcs/elevator-lo/u-deg">
        <function>
          <sum>
            <property>fcs/elevator-lo/cmd-deg</property>
            <product>
              <sum>
                <property>fcs/pitch-trim-cmd-norm</property>
                <property>fcs/elevator-cmd-norm</property>
              </sum>
              <value>20.0</value>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/n-pos">
        <function>
          <sum>
            <product>
              <value>0.9976958836752131</value>
              <property>fcs/elevator-lo/pos-deg</property>
            </product>
            <product>
              <value>0.009750839010684733</value>
              <property>fcs/elevator-lo/rate-dps</property>
            </product>
            <product>
              <value>4.03994750876054e-05</value>
              <property>fcs/elevator-lo/acc-dps2</property>
            </product>
            <product>
              <value>0.0023041163247868933</value>
              <property>fcs/elevator-lo/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/n-rate">
        <function>
          <sum>
            <product>
              <value>-0.6544714964192075</value>
              <property>fcs/elevator-lo/pos-deg</property>
            </product>
            <product>
              <value>0.9286127812754078</value>
              <property>fcs/elevator-lo/rate-dps</property>
            </product>
            <product>
              <value>0.007205672080165592</value>
              <property>fcs/elevator-lo/acc-dps2</property>
            </product>
            <product>
              <value>0.6544714964192077</value>
              <property>fcs/elevator-lo/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/n-acc">
        <function>
          <sum>
            <product>
              <value>-116.73188769868261</value>
              <property>fcs/elevator-lo/pos-deg</property>
            </product>
            <product>
              <value>-12.976170753502375</value>
              <property>fcs/elevator-lo/rate-dps</property>
            </product>
            <product>
              <value>0.4746554402249753</value>
              <property>fcs/elevator-lo/acc-dps2</property>
            </product>
            <product>
              <value>116.73188769868264</value>
              <property>fcs/elevator-lo/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/p-rate">
        <function>
          <max>
            <difference>
              <property>fcs/elevator-lo/pos-deg</property>
              <value>0.35000000000000003</value>
            </difference>
            <min>
              <sum>
                <property>fcs/elevator-lo/pos-deg</property>
                <value>0.35000000000000003</value>
              </sum>
              <property>fcs/elevator-lo/n-pos</property>
            </min>
          </max>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/at-stop">
        <function>
          <or>
            <le>
              <property>fcs/elevator-lo/p-rate</property>
              <property>fcs/elevator-lo/lower-deg</property>
            </le>
            <ge>
              <property>fcs/elevator-lo/p-rate</property>
              <property>fcs/elevator-lo/upper-deg</property>
            </ge>
          </or>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/pos">
        <function>
          <ifthen>
            <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <max>
              <property>fcs/elevator-lo/lower-deg</property>
              <min>
                <property>fcs/elevator-lo/upper-deg</property>
                <property>fcs/elevator-lo/u-deg</property>
              </min>
            </max>
            <max>
              <property>fcs/elevator-lo/lower-deg</property>
              <min>
                <property>fcs/elevator-lo/upper-deg</property>
                <property>fcs/elevator-lo/p-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-lo/pos-deg</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/rate">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-lo/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <max>
              <value>-35.0</value>
              <min>
                <value>35.0</value>
                <property>fcs/elevator-lo/n-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-lo/rate-dps</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/acc">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-lo/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <property>fcs/elevator-lo/n-acc</property>
          </ifthen>
        </function>
        <output>fcs/elevator-lo/acc-dps2</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-lo/pos-rad-fn">
        <function>
          <product>
            <property>fcs/elevator-lo/pos-deg</property>
            <value>0.017453292519943295</value>
          </product>
        </function>
        <output>fcs/elevator-lo/pos-rad</output>
      </fcs_function>
    </channel>
    <channel name="Elevator ro">
      <fcs_function name="fcs/elevator-ro/u-deg">
        <function>
          <sum>
            <property>fcs/elevator-ro/cmd-deg</property>
            <product>
              <sum>
                <property>fcs/pitch-trim-cmd-norm</property>
                <property>fcs/elevator-cmd-norm</property>
              </sum>
              <value>20.0</value>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/n-pos">
        <function>
          <sum>
            <product>
              <value>0.9976958836752131</value>
              <property>fcs/elevator-ro/pos-deg</property>
            </product>
            <product>
              <value>0.009750839010684733</value>
              <property>fcs/elevator-ro/rate-dps</property>
            </product>
            <product>
              <value>4.03994750876054e-05</value>
              <property>fcs/elevator-ro/acc-dps2</property>
            </product>
            <product>
              <value>0.0023041163247868933</value>
              <property>fcs/elevator-ro/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/n-rate">
        <function>
          <sum>
            <product>
              <value>-0.6544714964192075</value>
              <property>fcs/elevator-ro/pos-deg</property>
            </product>
            <product>
              <value>0.9286127812754078</value>
              <property>fcs/elevator-ro/rate-dps</property>
            </product>
            <product>
              <value>0.007205672080165592</value>
              <property>fcs/elevator-ro/acc-dps2</property>
            </product>
            <product>
              <value>0.6544714964192077</value>
              <property>fcs/elevator-ro/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/n-acc">
        <function>
          <sum>
            <product>
              <value>-116.73188769868261</value>
              <property>fcs/elevator-ro/pos-deg</property>
            </product>
            <product>
              <value>-12.976170753502375</value>
              <property>fcs/elevator-ro/rate-dps</property>
            </product>
            <product>
              <value>0.4746554402249753</value>
              <property>fcs/elevator-ro/acc-dps2</property>
            </product>
            <product>
              <value>116.73188769868264</value>
              <property>fcs/elevator-ro/u-deg</property>
            </product>
          </sum>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/p-rate">
        <function>
          <max>
            <difference>
              <property>fcs/elevator-ro/pos-deg</property>
              <value>0.35000000000000003</value>
            </difference>
            <min>
              <sum>
                <property>fcs/elevator-ro/pos-deg</property>
                <value>0.35000000000000003</value>
              </sum>
              <property>fcs/elevator-ro/n-pos</property>
            </min>
          </max>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/at-stop">
        <function>
          <or>
            <le>
              <property>fcs/elevator-ro/p-rate</property>
              <property>fcs/elevator-ro/lower-deg</property>
            </le>
            <ge>
              <property>fcs/elevator-ro/p-rate</property>
              <property>fcs/elevator-ro/upper-deg</property>
            </ge>
          </or>
        </function>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/pos">
        <function>
          <ifthen>
            <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <max>
              <property>fcs/elevator-ro/lower-deg</property>
              <min>
                <property>fcs/elevator-ro/upper-deg</property>
                <property>fcs/elevator-ro/u-deg</property>
              </min>
            </max>
            <max>
              <property>fcs/elevator-ro/lower-deg</property>
              <min>
                <property>fcs/elevator-ro/upper-deg</property>
                <property>fcs/elevator-ro/p-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-ro/pos-deg</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/rate">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-ro/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <max>
              <value>-35.0</value>
              <min>
                <value>35.0</value>
                <property>fcs/elevator-ro/n-rate</property>
              </min>
            </max>
          </ifthen>
        </function>
        <output>fcs/elevator-ro/rate-dps</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/acc">
        <function>
          <ifthen>
            <or>
              <eq>
                <property>simulation/channel-dt</property>
                <value>0.0</value>
              </eq>
              <eq>
                <property>fcs/elevator-ro/at-stop</property>
                <value>1.0</value>
              </eq>
            </or>
            <value>0.0</value>
            <property>fcs/elevator-ro/n-acc</property>
          </ifthen>
        </function>
        <output>fcs/elevator-ro/acc-dps2</output>
      </fcs_function>
      <fcs_function name="fcs/elevator-ro/pos-rad-fn">
        <function>
          <product>
            <property>fcs/elevator-ro/pos-deg</property>
            <value>0.017453292519943295</value>
          </product>
        </function>
        <output>fcs/elevator-ro/pos-rad</output>
      </fcs_function>
    </channel>
    <channel name="Elevator collective">
      <fcs_function name="fcs/elevator-collective-rad">
        <function>
          <sum>
            <product>
              <value>0.28</value>
              <property>fcs/elevator-li/pos-rad</property>
            </product>
            <product>
              <value>0.28</value>
              <property>fcs/elevator-ri/pos-rad</property>
            </product>
            <product>
              <value>0.22</value>
              <property>fcs/elevator-lo/pos-rad</property>
            </product>
            <product>
              <value>0.22</value>
              <property>fcs/elevator-ro/pos-rad</property>
            </product>
          </sum>
        </function>
        <output>fcs/elevator-pos-rad</output>
      </fcs_function>
    </channel>
    <channel name="Lateral hold" execute="fcs/lateral-hold/enable">
      <fcs_function name="fcs/lateral-hold/active">
        <function>
          <product>
            <property>fcs/lateral-hold/enable</property>
            <gt>
              <property>simulation/channel-dt</property>
              <value>0.0</value>
            </gt>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/lateral-hold/phi-err-rad">
        <function>
          <difference>
            <property>attitude/phi-rad</property>
            <property>fcs/lateral-hold/phi-ref-rad</property>
          </difference>
        </function>
      </fcs_function>
      <fcs_function name="fcs/lateral-hold/integral">
        <function>
          <product>
            <property>fcs/lateral-hold/active</property>
            <max>
              <value>-2.797037037037037</value>
              <min>
                <value>2.797037037037037</value>
                <sum>
                  <property>fcs/lateral-hold/integral</property>
                  <product>
                    <property>fcs/lateral-hold/phi-err-rad</property>
                    <property>simulation/channel-dt</property>
                  </product>
                </sum>
              </min>
            </max>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/lateral-hold/law">
        <function>
          <product>
            <property>fcs/lateral-hold/active</property>
            <max>
              <value>-0.5</value>
              <min>
                <value>0.5</value>
                <sum>
                  <product>
                    <value>-0.7865466101694916</value>
                    <property>fcs/lateral-hold/phi-err-rad</property>
                  </product>
                  <product>
                    <value>-0.12420550847457636</value>
                    <property>velocities/p-rad_sec</property>
                  </product>
                  <product>
                    <value>-0.178760593220339</value>
                    <property>fcs/lateral-hold/integral</property>
                  </product>
                </sum>
              </min>
            </max>
          </product>
        </function>
      </fcs_function>
      <actuator name="fcs/lateral-hold/servo">
        <input>fcs/lateral-hold/law</input>
        <rate_limit>2.5</rate_limit>
        <output>fcs/lateral-hold/aileron-cmd-norm</output>
      </actuator>
    </channel>
    <channel name="Roll">
      <summer name="Roll Trim Sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <input>fcs/lateral-hold/aileron-cmd-norm</input>
        <clipto>
          <min>-1</min>
          <max>1</max>
        </clipto>
      </summer>
      <aerosurface_scale name="Left Aileron Control">
        <input>fcs/roll-trim-sum</input>
        <gain>0.02</gain>
        <range>
          <min>-20</min>
          <max>15</max>
        </range>
        <output>fcs/left-aileron-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Right Aileron Control">
        <input>-fcs/roll-trim-sum</input>
        <gain>0.02</gain>
        <range>
          <min>-20</min>
          <max>15</max>
        </range>
        <output>fcs/right-aileron-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Left Aileron position normalized">
        <input>fcs/left-aileron-pos-deg</input>
        <domain>
          <min>-20</min>
          <max>15</max>
        </domain>
        <range>
          <min>-0.75</min>
          <max>1</max>
        </range>
        <output>fcs/left-aileron-pos-norm</output>
      </aerosurface_scale>
      <aerosurface_scale name="Right Aileron position normalized">
        <input>fcs/right-aileron-pos-deg</input>
        <domain>
          <min>-20</min>
          <max>15</max>
        </domain>
        <range>
          <min>-0.75</min>
          <max>1</max>
        </range>
        <output>fcs/right-aileron-pos-norm</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw damper switch">
      <fcs_function name="fcs/yaw-damper/r-rad_sec">
        <function>
          <product>
            <property>fcs/yaw-damper/enable</property>
            <property>velocities/r-rad_sec</property>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/yaw-damper/beta-rad">
        <function>
          <product>
            <property>fcs/yaw-damper/enable</property>
            <property>aero/beta-rad</property>
          </product>
        </function>
      </fcs_function>
    </channel>
    <channel name="Yaw">
      <pure_gain name="Yaw Damper Rate">
        <input>fcs/yaw-damper/r-rad_sec</input>
        <gain>2</gain>
      </pure_gain>
      <pure_gain name="Yaw Damper Beta">
        <input>fcs/yaw-damper/beta-rad</input>
        <gain>-5</gain>
      </pure_gain>
      <summer name="Yaw Trim Sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto>
          <min>-1</min>
          <max>1</max>
        </clipto>
      </summer>
      <summer name="Rudder Sum">
        <input>fcs/yaw-trim-sum</input>
        <input>fcs/yaw-damper-rate</input>
        <input>fcs/yaw-damper-beta</input>
        <clipto>
          <min>-1</min>
          <max>1</max>
        </clipto>
      </summer>
      <aerosurface_scale name="Rudder Control">
        <input>fcs/rudder-sum</input>
        <gain>0.01745</gain>
        <range>
          <min>-25</min>
          <max>25</max>
        </range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Rudder position normalized">
        <input>fcs/rudder-pos-deg</input>
        <domain>
          <min>-25</min>
          <max>25</max>
        </domain>
        <range>
          <min>-1</min>
          <max>1</max>
        </range>
        <output>fcs/rudder-pos-norm</output>
      </aerosurface_scale>
    </channel>
    <channel name="Autothrust" execute="fcs/autothrust/enable">
      <fcs_function name="fcs/autothrust/active">
        <function>
          <product>
            <property>fcs/autothrust/enable</property>
            <gt>
              <property>simulation/channel-dt</property>
              <value>0.0</value>
            </gt>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/cas-err-raw-kt">
        <function>
          <difference>
            <property>fcs/autothrust/cas-ref-kt</property>
            <property>velocities/vc-kts</property>
          </difference>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/cas-err-kt">
        <function>
          <product>
            <property>fcs/autothrust/active</property>
            <sum>
              <property>fcs/autothrust/cas-err-kt</property>
              <product>
                <value>0.2</value>
                <property>simulation/channel-dt</property>
                <difference>
                  <property>fcs/autothrust/cas-err-raw-kt</property>
                  <property>fcs/autothrust/cas-err-kt</property>
                </difference>
              </product>
            </sum>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/prop">
        <function>
          <product>
            <value>0.0272108843537415</value>
            <property>fcs/autothrust/cas-err-kt</property>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/integral">
        <function>
          <product>
            <property>fcs/autothrust/active</property>
            <max>
              <product>
                <value>-1.0</value>
                <property>fcs/throttle-cmd-norm[0]</property>
              </product>
              <min>
                <difference>
                  <value>1.0</value>
                  <property>fcs/throttle-cmd-norm[0]</property>
                </difference>
                <sum>
                  <property>fcs/autothrust/integral</property>
                  <product>
                    <value>0.0013605442176870752</value>
                    <property>fcs/autothrust/cas-err-kt</property>
                    <property>simulation/channel-dt</property>
                  </product>
                </sum>
              </min>
            </max>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/delta">
        <function>
          <product>
            <property>fcs/autothrust/active</property>
            <sum>
              <property>fcs/autothrust/prop</property>
              <property>fcs/autothrust/integral</property>
            </sum>
          </product>
        </function>
      </fcs_function>
      <fcs_function name="fcs/autothrust/throttle-0">
        <function>
          <max>
            <value>0.0</value>
            <min>
              <value>1.0</value>
              <sum>
                <property>fcs/throttle-cmd-norm[0]</property>
                <property>fcs/autothrust/delta</property>
              </sum>
            </min>
          </max>
        </function>
        <output>fcs/throttle-pos-norm[0]</output>
      </fcs_function>
      <fcs_function name="fcs/autothrust/throttle-1">
        <function>
          <max>
            <value>0.0</value>
            <min>
              <value>1.0</value>
              <sum>
                <property>fcs/throttle-cmd-norm[1]</property>
                <property>fcs/autothrust/delta</property>
              </sum>
            </min>
          </max>
        </function>
        <output>fcs/throttle-pos-norm[1]</output>
      </fcs_function>
    </channel>
    <channel name="Flaps">
      <kinematic name="Flaps Control">
        <input>fcs/flap-cmd-norm</input>
        <traverse>
          <setting>
            <position>0</position>
            <time>0</time>
          </setting>
          <setting>
            <position>1</position>
            <time>4</time>
          </setting>
          <setting>
            <position>2</position>
            <time>4</time>
          </setting>
          <setting>
            <position>5</position>
            <time>3</time>
          </setting>
          <setting>
            <position>10</position>
            <time>3</time>
          </setting>
          <setting>
            <position>15</position>
            <time>3</time>
          </setting>
          <setting>
            <position>25</position>
            <time>3</time>
          </setting>
          <setting>
            <position>30</position>
            <time>2</time>
          </setting>
          <setting>
            <position>40</position>
            <time>2</time>
          </setting>
        </traverse>
        <output>fcs/flap-pos-deg</output>
      </kinematic>
      <aerosurface_scale name="Flap position normalized">
        <input>fcs/flap-pos-deg</input>
        <domain>
          <min>0</min>
          <max>40</max>
        </domain>
        <range>
          <min>0</min>
          <max>1</max>
        </range>
        <output>fcs/flap-pos-norm</output>
      </aerosurface_scale>
    </channel>
    <channel name="Landing Gear">
      <kinematic name="Gear Control">
        <input>gear/gear-cmd-norm</input>
        <traverse>
          <setting>
            <position>0</position>
            <time>0</time>
          </setting>
          <setting>
            <position>1</position>
            <time>5</time>
          </setting>
        </traverse>
        <output>gear/gear-pos-norm</output>
      </kinematic>
    </channel>
    <channel name="Speedbrake">
      <kinematic name="Speedbrake">
        <input>fcs/speedbrake-cmd-norm</input>
        <traverse>
          <setting>
            <position>0</position>
            <time>0</time>
          </setting>
          <setting>
            <position>1</position>
            <time>2</time>
          </setting>
        </traverse>
        <output>fcs/speedbrake-pos-norm</output>
      </kinematic>
    </channel>
  </flight_control>
  <aerodynamics>
    <axis name="DRAG">
      <function name="aero/coefficient/CDo">
        <description>Drag_at_zero_lift</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <value>0.016</value>
        </product>
      </function>
      <function name="aero/coefficient/CDalpha">
        <description>Drag_due_to_alpha</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <independentVar lookup="column">fcs/flap-pos-deg</independentVar>
            <tableData>
                                0.0000	1.0000	25.0000	40.0000
                              -0.0873	0.0041	0.0000	0.0005	0.0014
                              -0.0698	0.0013	0.0004	0.0025	0.0041
                              -0.0524	0.0001	0.0023	0.0059	0.0084
                              -0.0349	0.0003	0.0057	0.0108	0.0141
                              -0.0175	0.0020	0.0105	0.0172	0.0212
                              0.0000	0.0052	0.0168	0.0251	0.0399
                              0.0175	0.0099	0.0248	0.0346	0.0502
                              0.0349	0.0162	0.0342	0.0457	0.0621
                              0.0524	0.0240	0.0452	0.0583	0.0755
                              0.0698	0.0334	0.0577	0.0724	0.0904
                              0.0873	0.0442	0.0718	0.0881	0.1068
                              0.1047	0.0566	0.0874	0.1053	0.1248
                              0.1222	0.0706	0.1045	0.1240	0.1443
                              0.1396	0.0860	0.1232	0.1442	0.1654
                              0.1571	0.0962	0.1353	0.1573	0.1790
                              0.1745	0.1069	0.1479	0.1708	0.1930
                              0.1920	0.1180	0.1610	0.1849	0.2075
                              0.2094	0.1298	0.1746	0.1995	0.2226
                              0.2269	0.1424	0.1892	0.2151	0.2386
                              0.2443	0.1565	0.2054	0.2323	0.2564
                              0.2618	0.1727	0.2240	0.2521	0.2767
                              0.2793	0.1782	0.2302	0.2587	0.2835
                              0.2967	0.1716	0.2227	0.2507	0.2753
                              0.3142	0.1618	0.2115	0.2388	0.2631
                              0.3316	0.1475	0.1951	0.2214	0.2451
                              0.3491	0.1097	0.1512	0.1744	0.1966
                          </tableData>
          </table>
        </product>
      </function>
      <function name="aero/coefficient/CDbeta">
        <description>Drag_due_to_sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/mag-beta-rad</property>
          <value>0.2000</value>
        </product>
      </function>
      <function name="aero/coefficient/CDgear">
        <description>Drag_due_to_landing_gear</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>gear/gear-pos-norm</property>
          <value>0.0400</value>
        </product>
      </function>
      <function name="aero/coefficient/CDspeedbrake">
        <description>Drag_due_to_speedbrake</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/speedbrake-pos-norm</property>
          <value>0.0400</value>
        </product>
      </function>
      <function name="aero/coefficient/CDde-li">
        <description>Drag due to |elevator li|</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs>
            <property>fcs/elevator-li/pos-rad</property>
          </abs>
          <value>0.014000000000000002</value>
        </product>
      </function>
      <function name="aero/coefficient/CDde-ri">
        <description>Drag due to |elevator ri|</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs>
            <property>fcs/elevator-ri/pos-rad</property>
          </abs>
          <value>0.014000000000000002</value>
        </product>
      </function>
      <function name="aero/coefficient/CDde-lo">
        <description>Drag due to |elevator lo|</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs>
            <property>fcs/elevator-lo/pos-rad</property>
          </abs>
          <value>0.011000000000000001</value>
        </product>
      </function>
      <function name="aero/coefficient/CDde-ro">
        <description>Drag due to |elevator ro|</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs>
            <property>fcs/elevator-ro/pos-rad</property>
          </abs>
          <value>0.011000000000000001</value>
        </product>
      </function>
    </axis>
    <axis name="SIDE">
      <function name="aero/coefficient/CYb">
        <description>Side_force_due_to_beta</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/beta-rad</independentVar>
            <tableData>
                              -0.3500	0.5000
                              0.0000	0.0000
                              0.3500	-0.5000
                          </tableData>
          </table>
        </product>
      </function>
    </axis>
    <axis name="LIFT">
      <function name="aero/coefficient/CLalpha">
        <description>Lift_due_to_alpha</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <independentVar lookup="column">fcs/flap-pos-deg</independentVar>
            <tableData>
                                0.0000	1.0000	9.0000	10.0000	40.0000
                              -0.0900	-0.2200	-0.2200	-0.1200	-0.1200	0.3200
                              0.0000	0.2500	0.2500	0.3500	0.3500	0.7500
                              0.0900	0.7300	0.7300	0.8300	0.8300	1.2300
                              0.1000	0.8300	0.8300	0.9300	0.9300	1.3300
                              0.1200	0.9200	0.9200	1.0200	1.0200	1.4200
                              0.1400	1.0200	1.0200	1.1200	1.1200	1.5200
                              0.1600	1.0800	1.0800	1.1800	1.1800	1.5800
                              0.1700	1.1300	1.1300	1.2300	1.2300	1.6300
                              0.1900	1.1900	1.1900	1.2900	1.2900	1.6900
                              0.2100	1.2500	1.2500	1.3500	1.3500	1.7700
                              0.2400	1.3500	1.3700	1.4700	1.4800	1.9300
                              0.2600	1.4400	1.4700	1.5700	1.6200	2.1200
                              0.2800	1.4700	1.5100	1.6100	1.7800	2.4000
                              0.3000	1.5000	1.5600	1.6600	1.9000	2.3000
                              0.3200	1.4700	1.6100	1.6000	1.7000	2.0300
                              0.3400	1.3500	1.5000	1.4100	1.5000	1.5300
                              0.3600	1.1500	1.2000	1.2000	1.2000	1.2000
                          </tableData>
          </table>
        </product>
      </function>
      <function name="aero/coefficient/CLDe-li">
        <description>Lift due to elevator li</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-li/pos-rad</property>
          <value>0.054040000000000005</value>
        </product>
      </function>
      <function name="aero/coefficient/CLDe-ri">
        <description>Lift due to elevator ri</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-ri/pos-rad</property>
          <value>0.054040000000000005</value>
        </product>
      </function>
      <function name="aero/coefficient/CLDe-lo">
        <description>Lift due to elevator lo</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-lo/pos-rad</property>
          <value>0.042460000000000005</value>
        </product>
      </function>
      <function name="aero/coefficient/CLDe-ro">
        <description>Lift due to elevator ro</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-ro/pos-rad</property>
          <value>0.042460000000000005</value>
        </product>
      </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/coefficient/Clb">
        <description>Roll_moment_due_to_beta</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <table>
            <independentVar>aero/beta-rad</independentVar>
            <tableData>
                              -0.3500	0.0100
                              0.0000	0.0000
                              0.3500	-0.0100
                          </tableData>
          </table>
        </product>
      </function>
      <function name="aero/coefficient/Clp">
        <description>Roll_moment_due_to_roll_rate_(roll_damping)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.5000</value>
        </product>
      </function>
      <function name="aero/coefficient/Clr">
        <description>Roll_moment_due_to_yaw_rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.0050</value>
        </product>
      </function>
      <function name="aero/coefficient/Clda">
        <description>Roll_moment_due_to_aileron</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.2000</value>
        </product>
      </function>
      <function name="aero/coefficient/Cldr">
        <description>Roll_moment_due_to_rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.0050</value>
        </product>
      </function>
      <function name="aero/coefficient/Clde-li">
        <description>Rolling moment due to elevator li</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-li/pos-rad</property>
          <value>0.24318</value>
        </product>
      </function>
      <function name="aero/coefficient/Clde-ri">
        <description>Rolling moment due to elevator ri</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-ri/pos-rad</property>
          <value>-0.24318</value>
        </product>
      </function>
      <function name="aero/coefficient/Clde-lo">
        <description>Rolling moment due to elevator lo</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-lo/pos-rad</property>
          <value>0.53075</value>
        </product>
      </function>
      <function name="aero/coefficient/Clde-ro">
        <description>Rolling moment due to elevator ro</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-ro/pos-rad</property>
          <value>-0.53075</value>
        </product>
      </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/coefficient/Cmo">
        <description>Pitching_moment_at_zero_alpha</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <table>
            <independentVar>fcs/flap-pos-deg</independentVar>
            <tableData>
                              0.0000	0.0400
                              40.0000	-0.1000
                          </tableData>
          </table>
        </product>
      </function>
      <function name="aero/coefficient/Cmalpha">
        <description>Pitch_moment_due_to_alpha</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property>
          <value>-4.0000</value>
        </product>
      </function>
      <function name="aero/coefficient/Cmq">
        <description>Pitch_moment_due_to_pitch_rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-10.0000</value>
        </product>
      </function>
      <function name="aero/coefficient/Cmadot">
        <description>Pitch_moment_due_to_alpha_rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value>-12.0000</value>
        </product>
      </function>
      <function name="aero/coefficient/CmDe-li">
        <description>Pitching moment due to elevator li</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-li/pos-rad</property>
          <value>-0.42000000000000004</value>
        </product>
      </function>
      <function name="aero/coefficient/CmDe-ri">
        <description>Pitching moment due to elevator ri</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-ri/pos-rad</property>
          <value>-0.42000000000000004</value>
        </product>
      </function>
      <function name="aero/coefficient/CmDe-lo">
        <description>Pitching moment due to elevator lo</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-lo/pos-rad</property>
          <value>-0.33</value>
        </product>
      </function>
      <function name="aero/coefficient/CmDe-ro">
        <description>Pitching moment due to elevator ro</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-ro/pos-rad</property>
          <value>-0.33</value>
        </product>
      </function>
    </axis>
    <axis name="YAW">
      <function name="aero/coefficient/Cnr">
        <description>Yaw_moment_due_to_yaw_rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.0400</value>
        </product>
      </function>
      <function name="aero/coefficient/Cnb">
        <description>Yaw_moment_due_to_beta</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>0.2000</value>
        </product>
      </function>
      <function name="aero/coefficient/Cndr">
        <description>Yaw_moment_due_to_rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.5000</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
