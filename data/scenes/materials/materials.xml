<!-- Every BSDF and emitter plugin kestrel has, in one frame: a row of spheres of each
     material on a diffuse floor, lit by an environment map (sky.exr, ours), a spot
     light and a directional light. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="192"/>
    <default name="resy" value="96"/>
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="62"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 7.5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="0.8"/>
        <transform name="to_world"><rotate y="1" angle="30"/></transform>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-2, 4, 3" target="-1, 0, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="25"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" x="1" y="-1.5" z="-0.5"/>
        <rgb name="irradiance" value="0.6, 0.6, 0.7"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.42, 0.4"/></bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-3.5" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-2.3" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="conductor"><string name="material" value="Cu"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.15" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="roughdielectric">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.2"/>
            <string name="int_ior" value="water"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.15" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.1, 0.3, 0.7"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="2.3" y="0.5" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.25"/>
            <rgb name="diffuse_reflectance" value="0.7, 0.2, 0.1"/>
            <boolean name="nonlinear" value="true"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.5" y="0.5"/>
            <rotate y="1" angle="-25"/>
            <translate x="3.5" y="0.5" z="0"/>
        </transform>
        <bsdf type="thindielectric"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="3.7" y="0.3" z="-0.8"/><float name="radius" value="0.3"/>
        <bsdf type="roughconductor">
            <string name="material" value="Al"/>
            <float name="alpha_u" value="0.05"/>
            <float name="alpha_v" value="0.4"/>
        </bsdf>
    </shape>
</scene>
